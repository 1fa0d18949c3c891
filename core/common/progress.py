"""Progress reporting and cancellation shared by the long-running entry points.

A caller passes ``progress(fraction, message)``; raising from it (any exception, or
KeyboardInterrupt) is how a UI cancels: the computation stops with :class:`core.errors.Cancelled`
and keeps nothing.
"""

from ..errors import Cancelled

__all__ = ["reporter"]


def reporter(progress, what):
    """Wrap the caller's callback -> ``report(fraction, message)`` (a no-op when ``progress`` is None).

    Fractions are clamped to [0, 1]; an exception raised by ``progress`` becomes
    ``Cancelled("<what> cancelled during: <message>")``.
    """
    if progress is None:
        return lambda fraction, message: None

    def report(fraction, message):
        try:
            progress(float(min(max(fraction, 0.0), 1.0)), message)
        except (Exception, KeyboardInterrupt) as exc:       # the caller's way to cancel
            raise Cancelled(f"{what} cancelled during: {message}") from exc
    return report
