"""When a periodic update counts as at or after a scheduled time."""


def at_or_after(time: float, scheduled: float, period: float) -> bool:
    """Whether an update at `time` [s] of a periodic event of `period` [s] is at or after
    `scheduled` [s]. Half a period of slack: periodic event times carry rounding error, and
    the update nearest `scheduled` must count whichever side of it its time was rounded to."""
    return time >= scheduled - 0.5 * period
