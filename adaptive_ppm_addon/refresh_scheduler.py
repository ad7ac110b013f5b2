"""When the render loop streams the image into Blender's render result.

A refresh (read the image, copy it into the result, let Blender redraw) costs
tens of milliseconds at 1080p, more on a slow or busy machine. Streaming may
take at most `share` of the render time, the first and the final image
included:
- the first image streams after the first pass, whatever it costs (the user
  must see something);
- a later refresh is due when at least `min_interval` (the user's Refresh
  Interval) has passed since the last one and the time spent streaming so far,
  plus this refresh and the final image (each estimated at the last measured
  refresh cost), stays within `share` of the time elapsed since the start. With
  a refresh cost c that is about one refresh every c / share seconds: the
  interval follows the cost measured on this machine, during this render;
- the final image always streams.
So a render of T seconds streams for about max(share * T, first + final image).

Pure Python with the clock injected (a callable returning seconds), so that
tests drive it with a fake clock.
"""
from contextlib import contextmanager

# Of the product's 5% streaming budget (issue 3), 1% is left for the final image
# costing more than the estimate (it also writes the map passes) and for noise.
STREAMING_SHARE = 0.04


class RefreshScheduler:
    def __init__(self, clock, share=STREAMING_SHARE, min_interval=0.0):
        self.clock = clock
        self.share = share
        self.min_interval = min_interval
        self.start = clock()
        self.spent = 0.0        # seconds spent refreshing, all refreshes so far
        self.last_cost = 0.0    # seconds of the last refresh
        self.last_end = None    # clock() when the last refresh ended; None before the first image
        self.refreshes = 0

    def due(self):
        """Whether to stream now (asked after each finished pass; the final image is not asked)."""
        if self.last_end is None:
            return True  # the first image
        now = self.clock()
        if now - self.last_end < self.min_interval:
            return False
        # This refresh and the final one, at the measured cost, must fit in the budget so far.
        return self.spent + 2.0 * self.last_cost <= self.share * (now - self.start)

    @contextmanager
    def refreshing(self):
        """Wraps one refresh (also the final image): its cost is measured and counted."""
        begin = self.clock()
        try:
            yield
        finally:
            end = self.clock()
            self.last_cost = end - begin
            self.spent += self.last_cost
            self.last_end = end
            self.refreshes += 1
