"""If this fails, the render loop's refresh scheduler streams the image too often for its
measured cost (streaming would exceed its share of the render on a slow or busy machine),
withholds the first image, or leaves the final image out of the budget.
Driven by a fake clock: no test here depends on the machine's speed."""
import pytest

from adaptive_ppm_addon.refresh_scheduler import STREAMING_SHARE, RefreshScheduler


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def refresh(scheduler, clock, cost):
    with scheduler.refreshing():
        clock.now += cost


def simulate(pass_seconds, refresh_cost, passes, min_interval=0.0):
    """A render of `passes` passes, each `pass_seconds` long, asking the scheduler after each
    pass as the render loop does; the final image streams at the end.
    Returns (scheduler, passes after which a refresh ran, total seconds)."""
    clock = FakeClock()
    scheduler = RefreshScheduler(clock, min_interval=min_interval)
    refreshed_after = []
    for done in range(1, passes + 1):
        clock.now += pass_seconds
        if done < passes and scheduler.due():
            refresh(scheduler, clock, refresh_cost)
            refreshed_after.append(done)
    refresh(scheduler, clock, refresh_cost)  # the final image
    return scheduler, refreshed_after, clock.now - scheduler.start


def test_the_first_image_streams_after_the_first_pass_whatever_it_costs():
    clock = FakeClock()
    scheduler = RefreshScheduler(clock, min_interval=5.0)
    clock.now = 0.001  # a pass far shorter than a refresh
    assert scheduler.due()
    refresh(scheduler, clock, 0.5)
    assert scheduler.refreshes == 1 and scheduler.spent == pytest.approx(0.5)
    assert not scheduler.due(), "nothing more until the budget and the interval allow"


def test_the_interval_follows_the_measured_refresh_cost():
    # After the first image (cost c), the next refresh is due once the time spent so far, plus this
    # refresh and the final one at cost c, fits in the share: c + 2c <= share * t, t = 3c / share.
    for cost in (0.03, 0.3):
        clock = FakeClock()
        scheduler = RefreshScheduler(clock)
        refresh(scheduler, clock, cost)
        earliest = 3 * cost / STREAMING_SHARE
        clock.now = earliest * 0.99
        assert not scheduler.due(), cost
        clock.now = earliest * 1.01
        assert scheduler.due(), cost


def test_a_costlier_refresh_spreads_the_later_ones():
    clock = FakeClock()
    scheduler = RefreshScheduler(clock)
    refresh(scheduler, clock, 0.05)
    clock.now = 10.0
    assert scheduler.due()
    refresh(scheduler, clock, 0.4)  # the machine got busy: this refresh took 8 times longer
    # 0.45 spent + 2 * 0.4 must fit: not before 1.25 / share = 31.25 s.
    clock.now = 31.0
    assert not scheduler.due()
    clock.now = 31.5
    assert scheduler.due()


def test_the_user_interval_is_a_minimum():
    clock = FakeClock()
    scheduler = RefreshScheduler(clock, min_interval=2.0)
    refresh(scheduler, clock, 0.0)  # free refreshes: only the interval limits them
    clock.now = 1.99
    assert not scheduler.due()
    clock.now = 2.0
    assert scheduler.due()


def test_free_refreshes_with_no_interval_stream_after_every_pass():
    _, refreshed_after, _ = simulate(pass_seconds=0.1, refresh_cost=0.0, passes=20)
    assert refreshed_after == list(range(1, 20))


@pytest.mark.parametrize("pass_seconds, refresh_cost", [
    (0.01, 0.03),   # very short passes on a fast machine: refreshes grouped over many passes
    (0.01, 0.3),    # the same on a slow or busy Blender: ten times the refresh cost
    (2.0, 0.05),    # long passes: the budget allows a refresh after most of them
    (0.1, 0.2),     # a refresh costlier than a pass
])
def test_streaming_stays_within_its_share_first_and_final_image_included(pass_seconds, refresh_cost):
    passes = int(20.0 / pass_seconds)  # a 20 s render
    scheduler, refreshed_after, total = simulate(pass_seconds, refresh_cost, passes)
    assert refreshed_after[0] == 1, "the first image after the first pass"
    assert scheduler.refreshes == len(refreshed_after) + 1, "and the final image, counted in spent"
    assert scheduler.spent == pytest.approx(refresh_cost * scheduler.refreshes)
    assert scheduler.spent <= STREAMING_SHARE * total + 1e-9, (scheduler.spent, total)
    # The budget is used, not only respected: a refresh after every pass, or streaming within one
    # refresh and one pass of the share.
    after_every_pass = refreshed_after == list(range(1, passes))
    assert after_every_pass or (
        scheduler.spent >= STREAMING_SHARE * total - 2 * refresh_cost - STREAMING_SHARE * pass_seconds)


def test_a_short_render_streams_only_the_first_and_the_final_image():
    # Nothing beyond the two images the user must see, however fast the passes.
    scheduler, refreshed_after, total = simulate(pass_seconds=0.01, refresh_cost=0.05, passes=100)
    assert refreshed_after == [1] and scheduler.refreshes == 2
