"""Exception and warning types of the CardioMap engine.

Every problem with the caller's input raises :class:`InputError`; its message names
what is wrong and how to fix it.  Points that cannot be mapped cleanly are never
dropped: they are flagged (see :mod:`core.constants` ``FLAG_*``) and, when the
caller did not ask for the flags, a :class:`MappingWarning` says how many.
"""

__all__ = ["CardioMapError", "InputError", "ComputationError", "Cancelled", "MappingWarning"]


class CardioMapError(Exception):
    """Base class of every error raised on purpose by ``core``."""


class InputError(CardioMapError, ValueError):
    """The input (mesh, landmarks, settings) cannot be used; the message says why and what to do."""


class ComputationError(CardioMapError, RuntimeError):
    """A numerical stage failed on valid-looking input (e.g. a solve that did not converge)."""


class Cancelled(CardioMapError):
    """The caller's ``progress`` callback raised: the computation stopped cleanly, nothing was kept."""


class MappingWarning(UserWarning):
    """Some points were flagged while mapping (outside S, inside H, stalled, ...)."""
