"""Exception and warning types of the CardioMap engine.

Every problem with the caller's input raises :class:`InputError`; its message names
what is wrong and how to fix it.  Points that cannot be mapped cleanly are never
dropped: they are flagged (see :mod:`core.constants` ``FLAG_*``) and, when the
caller did not ask for the flags, a :class:`MappingWarning` says how many.
"""

__all__ = ["CardioMapError", "InputError", "ComputationError", "Cancelled", "MappingWarning", "Note",
           "NOTE_LEVELS"]

NOTE_LEVELS = ("info", "warning")


class CardioMapError(Exception):
    """Base class of every error raised on purpose by ``core``."""


class InputError(CardioMapError, ValueError):
    """The input (mesh, landmarks, settings) cannot be used; the message says why and what to do.

    ``fix``: where the message names one remedy, the name of the public function or setting
    that applies it (as :attr:`Note.fix`), else ``""``.
    """

    def __init__(self, *args, fix=""):
        super().__init__(*args)
        self.fix = fix

    @property
    def text(self):
        """The message without the fix's name (what a user interface shows beside its button)."""
        return str(self.args[0]) if self.args else ""

    def __str__(self):
        text = self.text
        return f"{text} (fix: {self.fix})" if self.fix and "(fix: " not in text else text


class ComputationError(CardioMapError, RuntimeError):
    """A numerical stage failed on valid-looking input (e.g. a solve that did not converge)."""


class Cancelled(CardioMapError):
    """The caller's ``progress`` callback raised: the computation stopped cleanly, nothing was kept."""


class MappingWarning(UserWarning):
    """Some points were flagged while mapping (outside S, inside H, stalled, ...)."""


class Note(str):
    """One remark of an engine report: the text (the string itself), its level and its fix.

    ``level``: ``"info"`` (what the engine did, nothing to do) or ``"warning"`` (needs the
    user's attention). ``fix``: the name of the public function of ``core`` or of the setting
    (a keyword of the call, or a field of :class:`core.FrameSettings`) that addresses it, or
    ``""``. A ``Note`` is a ``str``, so reports that listed plain strings read the same;
    ``note.text`` is the plain string.
    """

    def __new__(cls, text, level="info", fix=""):
        if level not in NOTE_LEVELS:
            raise ValueError(f"a note's level is one of {NOTE_LEVELS}, got {level!r}")
        self = super().__new__(cls, text)
        self.level, self.fix = level, str(fix)
        return self

    @property
    def text(self):
        """The note's text, a plain ``str``."""
        return str.__str__(self)

    @property
    def warning(self):
        """True for a note that needs the user's attention."""
        return self.level == "warning"

    def to_dict(self):
        """``{"text", "level", "fix"}`` (JSON-ready); :meth:`from_value` reads it back."""
        return {"text": self.text, "level": self.level, "fix": self.fix}

    @classmethod
    def from_value(cls, value, level="info"):
        """A Note from a Note, a :meth:`to_dict` dict or a plain string (then of ``level``)."""
        if isinstance(value, Note):
            return value
        if isinstance(value, dict):
            return cls(value["text"], value.get("level", level), value.get("fix", ""))
        return cls(str(value), level)

    def __reduce__(self):
        return (Note, (self.text, self.level, self.fix))


def info(text, fix=""):
    """A :class:`Note` of level ``"info"``."""
    return Note(text, "info", fix)


def warning(text, fix=""):
    """A :class:`Note` of level ``"warning"``."""
    return Note(text, "warning", fix)
