"""The cohort manifest: one CSV row per heart, checked once, with errors naming row and column.

Columns ``id,detailed,surface,ventricle,septal,apex`` (in any order; more columns are kept as
``extra`` and travel to ``summary.csv``, e.g. a ``group``), and optionally ``partner``: the id
of the row holding the other ventricle of the same heart, whose surface gives automatic
landmarks (:func:`core.propose_rv_insertions`, :func:`core.lv_septal_from_rv`), and ``closing``
(mm): the closing radius of :func:`core.bounding_surface` when S is extracted from M (about half
the widest gap between trabeculae to bridge).  Relative paths are relative to the manifest's
folder.
"""

import csv
import io
import os
import re
from dataclasses import dataclass, field

from ..constants import VENTRICLES
from ..errors import InputError

__all__ = ["HeartSpec", "read_manifest", "REQUIRED_COLUMNS"]

REQUIRED_COLUMNS = ("id", "detailed", "surface", "ventricle", "septal", "apex")
_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")


@dataclass(frozen=True)
class HeartSpec:
    """One heart of the manifest (paths absolute).

    Attributes
    ----------
    id : str
    detailed : str, path of M; surface : str or None (None: extract S from M)
    ventricle : "LV" or "RV"
    septal : (int, int) or None, vertex indices of S (None: automatic landmarks)
    apex : int or None
    partner : HeartSpec or None, the other ventricle of the same heart (automatic landmarks)
    closing : float or None, mm, closing radius for the extraction of S
    extra : dict, the manifest's other columns
    row : int, line of the row in the manifest
    """
    id: str
    detailed: str
    surface: str
    ventricle: str
    septal: tuple
    apex: int
    partner: "HeartSpec" = None
    closing: float = None
    extra: dict = field(default_factory=dict)
    row: int = 0


def _fail(path, row, msg):
    raise InputError(f"{path}, line {row}: {msg}")


def _index(text, path, row, column):
    try:
        value = int(text)
    except ValueError:
        _fail(path, row, f"{column} {text!r} is not a vertex index; give a non-negative integer "
                         "or leave it empty")
    if value < 0:
        _fail(path, row, f"{column} {value} is negative; vertex indices start at 0")
    return value


def _septal(text, path, row):
    if not text:
        return None
    parts = [p.strip() for p in text.split(";")]
    if len(parts) != 2:
        _fail(path, row, f"septal {text!r} must be two vertex indices of S written 'i;j' "
                         "(or empty for automatic landmarks)")
    i, j = (_index(p, path, row, "septal") for p in parts)
    if i == j:
        _fail(path, row, f"septal {text!r} names the same vertex twice; give two distinct vertices")
    return i, j


def _path(text, base, path, row, column, required):
    if not text:
        if required:
            _fail(path, row, f"{column} is empty; give the path of the mesh (relative to the manifest)")
        return None
    full = os.path.normpath(os.path.join(base, text))
    if not os.path.isfile(full):
        _fail(path, row, f"{column} file {full} does not exist; fix the path (relative paths are "
                         "relative to the manifest's folder)")
    return full


def _closing(text, surface, path, row):
    if not text:
        return None
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0:
        _fail(path, row, f"closing {text!r} must be a positive radius in mm (or empty)")
    if surface is not None:
        _fail(path, row, "closing applies only when S is extracted from M (empty surface)")
    return value


def _spec(r, base, path, row):
    hid = r["id"]
    if not _ID.match(hid):
        _fail(path, row, f"id {hid!r} must be letters, digits, '.', '_' or '-' (it names a folder)")
    ventricle = r["ventricle"].upper()
    if ventricle not in VENTRICLES:
        _fail(path, row, f"ventricle {r['ventricle']!r} must be LV or RV")
    surface = _path(r["surface"], base, path, row, "surface", required=False)
    septal = _septal(r["septal"], path, row)
    if septal is not None and surface is None:
        _fail(path, row, "septal indices refer to vertices of S, but surface is empty (S is extracted "
                         "from M): give the surface, or leave septal empty for automatic landmarks")
    apex = _index(r["apex"], path, row, "apex") if r["apex"] else None
    if apex is not None and surface is None:
        _fail(path, row, "apex refers to a vertex of S, but surface is empty: give the surface, or "
                         "leave apex empty")
    closing = _closing(r.get("closing", ""), surface, path, row)
    extra = {k: v for k, v in r.items() if k not in REQUIRED_COLUMNS + ("partner", "closing")}
    return HeartSpec(hid, _path(r["detailed"], base, path, row, "detailed", True), surface,
                     ventricle, septal, apex, None, closing, extra, row)


def _link_partners(specs, partners, path):
    by_id = {s.id: s for s in specs}
    out = []
    for s in specs:
        p = partners.get(s.id)
        if p:
            if p not in by_id or p == s.id:
                _fail(path, s.row, f"partner {p!r} is not the id of another row of the manifest")
            other = by_id[p]
            if other.ventricle == s.ventricle:
                _fail(path, s.row, f"partner {p!r} is also an {s.ventricle}; a partner is the other "
                                   "ventricle of the same heart")
            s = HeartSpec(**{**s.__dict__, "partner": other})
        out.append(s)
    return out


def read_manifest(path):
    """Read and check a cohort manifest -> list of :class:`HeartSpec` (manifest order).

    Raises
    ------
    InputError
        Missing columns, duplicate ids, bad ventricle/landmarks, missing files (the message
        names the line and the column); a file that is not UTF-8 CSV text.
    """
    path = os.fspath(path)
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            text = fh.read()
        if "\0" in text:
            raise InputError(f"{path} holds a NUL character (number {text.index(chr(0))}): it is not a "
                             "text file; save the manifest as CSV text in UTF-8")
        rows = list(csv.DictReader(io.StringIO(text, newline="")))
        header = rows[0].keys() if rows else []
    except OSError as exc:
        raise InputError(f"cannot read the manifest {path}: {exc.strerror}; check the path") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{path} is not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset "
                         f"{exc.start}); save the manifest as CSV in UTF-8") from None
    except csv.Error as exc:
        raise InputError(f"{path} is not a readable CSV file ({exc}); save the manifest as plain "
                         "CSV text, one heart a line") from None
    if not rows:
        raise InputError(f"{path} holds no hearts; write a header line "
                         f"'{','.join(REQUIRED_COLUMNS)}' and one row per heart")
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise InputError(f"{path} lacks the column(s) {', '.join(missing)}; the header must name "
                         f"{','.join(REQUIRED_COLUMNS)}")
    base = os.path.dirname(os.path.abspath(path))
    specs, partners, seen = [], {}, {}
    for k, r in enumerate(rows, start=2):
        r = {key: (val or "").strip() for key, val in r.items() if key is not None}
        if r["id"] in seen:
            _fail(path, k, f"id {r['id']!r} already used on line {seen[r['id']]}; ids must be unique")
        seen[r["id"]] = k
        specs.append(_spec(r, base, path, k))
        partners[r["id"]] = r.get("partner", "")
    return _link_partners(specs, partners, path)
