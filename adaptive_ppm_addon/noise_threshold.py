"""Noise Threshold: the render stops once the image's estimated relative error has fallen to it.

The estimate is the engine's (Renderer.error_estimate(), native/src/error_estimate.h): the RMSE of
the pixels' estimated errors, bias included, over the pixels that receive light, divided by their
mean luminance. It exists once the pixels have two blocks of passes ('estimated'); before that the
render cannot stop on it. The error trend also predicts when the threshold will be reached: a
straight line through log(error) against log(passes), fitted over the later half of the passes
recorded (the early passes fall faster than the rest, as the radii settle), with the seconds per
pass so far.
"""
import math

# Fewest recorded estimates the prediction fits a line through.
PREDICTION_POINTS = 4


class ErrorTrend:
    """The relative error after each pass, against a threshold (0: off)."""

    def __init__(self, threshold):
        self.threshold = float(threshold)
        self.history = []  # (passes, seconds since the render began, relative error), estimated ones only

    @property
    def active(self):
        return self.threshold > 0.0

    def record(self, passes, seconds, estimate):
        """estimate: a dict as Renderer.error_estimate() returns it."""
        if estimate.get("estimated"):
            self.history.append((int(passes), float(seconds), float(estimate["relative"])))

    @property
    def latest(self):
        return self.history[-1][2] if self.history else None

    def reached(self):
        return self.active and self.latest is not None and self.latest <= self.threshold

    def passes_to_threshold(self):
        """The pass count at which the fitted trend meets the threshold, or None while the trend is
        too short, not falling, or the threshold is off."""
        if not self.active or len(self.history) < PREDICTION_POINTS:
            return None
        last_passes = self.history[-1][0]
        later = [(n, e) for n, _, e in self.history if n >= last_passes / 2 and e > 0]
        if len(later) < PREDICTION_POINTS:
            later = [(n, e) for n, _, e in self.history[-PREDICTION_POINTS:] if e > 0]
        if len(later) < PREDICTION_POINTS or later[0][0] == later[-1][0]:
            return None
        xs = [math.log(n) for n, _ in later]
        ys = [math.log(e) for _, e in later]
        mean_x, mean_y = sum(xs) / len(xs), sum(ys) / len(ys)
        spread = sum((x - mean_x) ** 2 for x in xs)
        slope = sum((x - mean_x) * (y - mean_y) for x, y in zip(xs, ys)) / spread
        if not slope < 0:
            return None
        # log(threshold) = mean_y + slope (log(n) - mean_x)
        return max(math.exp(mean_x + (math.log(self.threshold) - mean_y) / slope), float(last_passes))

    def passes_to_go(self):
        """Passes still to go until the threshold, from the errors alone, or None (see passes_to_threshold)."""
        target = self.passes_to_threshold()
        return None if target is None else target - self.history[-1][0]

    def seconds_to_threshold(self):
        """Seconds still to go until the threshold: the passes to go at this render's pace so far, or None."""
        to_go = self.passes_to_go()
        if to_go is None:
            return None
        passes, seconds, _ = self.history[-1]
        return to_go * seconds / passes

    def fraction_done(self):
        """How far the error has come from its first estimate to the threshold, on a log scale (0 to 1)."""
        if not self.active or not self.history:
            return 0.0
        first, latest = self.history[0][2], self.history[-1][2]
        if latest <= self.threshold:
            return 1.0
        if first <= self.threshold or first <= 0 or latest <= 0:
            return 0.0
        return min(max(math.log(first / latest) / math.log(first / self.threshold), 0.0), 1.0)

    def words(self):
        """The progress line's part: the estimate against the threshold."""
        if self.latest is None:
            return f"Error -- / {self.threshold:.4g}"
        return f"Error {self.latest:.4g} / {self.threshold:.4g}"
