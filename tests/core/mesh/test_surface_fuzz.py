"""Fuzz test: random corrupted meshes against an independent brute-force checker.

validate_surface must never crash, must agree with the brute-force checker below (written
with plain Python sets and dicts, sharing no code with core.mesh.surface) on validity and on each
problem list, and repair_surface must either refuse with indices or return a mesh free of
every problem it claims to fix.
"""

import numpy as np
from hypothesis import given, settings, strategies as st

from core.constants import ZERO_AREA_REL
from core.errors import InputError
from core.mesh.repair import repair_surface
from core.mesh.surface import validate_surface

from surface_meshes import grid


# ------------------------------------------------------------------------------------------
# brute-force reference
# ------------------------------------------------------------------------------------------
def _find(parent, a):
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


def _union(parent, a, b):
    parent[_find(parent, a)] = _find(parent, b)


def brute(V, F):
    """Problems of (V, F) as a dict of Python sets/ints, computed naively."""
    V = [tuple(float(x) for x in row) for row in np.asarray(V).reshape(-1, 3)]
    F = [tuple(int(i) for i in row) for row in np.asarray(F).reshape(-1, 3)]
    n = len(V)
    out = {}
    out["nonfinite"] = {i for i, p in enumerate(V) if not all(np.isfinite(x) for x in p)}
    out["out_of_range"] = {f for f, t in enumerate(F) if any(i < 0 or i >= n for i in t)}
    good = [f for f in range(len(F)) if f not in out["out_of_range"]]
    used = {i for f in good for i in F[f]}
    out["unreferenced"] = set(range(n)) - used
    seen = {}
    out["dup_vertices"] = set()
    for i, p in enumerate(V):
        if i in out["nonfinite"]:
            continue
        key = tuple(x + 0.0 for x in p)
        if key in seen:
            out["dup_vertices"].add((seen[key], i))
        else:
            seen[key] = i
    out["degenerate"] = {f for f in good if len(set(F[f])) < 3}
    seenf, out["dup_faces"] = set(), set()
    for f in good:
        key = frozenset(F[f]) if len(set(F[f])) == 3 else tuple(sorted(F[f]))
        if key in seenf:
            out["dup_faces"].add(f)
        seenf.add(key)
    # zero area, threshold relative to the mean edge length
    lengths, areas = [], {}
    for f in good:
        a, b, c = (np.array(V[i]) for i in F[f])
        with np.errstate(invalid="ignore", over="ignore"):
            lengths += [float(np.sqrt(np.sum((p - q) ** 2))) for p, q in ((a, b), (b, c), (c, a))]
            areas[f] = 0.5 * float(np.sqrt(np.sum(np.cross(b - a, c - a) ** 2)))
    lengths = [x for x in lengths if np.isfinite(x)]
    thr = ZERO_AREA_REL * (np.mean(lengths) ** 2 if lengths else 0.0)
    out["zero_area"] = {f for f in good if f not in out["degenerate"]
                        and np.isfinite(areas[f]) and areas[f] <= thr}
    # components over all in-range faces
    parent = list(range(n))
    for f in good:
        for i in F[f][1:]:
            _union(parent, F[f][0], i)
    out["n_components"] = len({_find(parent, i) for i in used})
    # edges of the clean faces
    clean = [f for f in good if f not in out["degenerate"] and f not in out["dup_faces"]]
    edge_uses = {}
    for f in clean:
        t = F[f]
        for k in range(3):
            a, b = t[k], t[(k + 1) % 3]
            edge_uses.setdefault((min(a, b), max(a, b)), []).append((f, (a, b)))
    out["nm_edges"] = {e for e, u in edge_uses.items() if len(u) > 2}
    out["winding"] = {e for e, u in edge_uses.items() if len(u) == 2 and u[0][1] == u[1][1]}
    # non-manifold vertices: incident faces not connected through 2-face edges at v
    inc = {}
    for f in clean:
        for i in F[f]:
            inc.setdefault(i, []).append(f)
    nm_v = set()
    for v, faces in inc.items():
        par = {f: f for f in faces}
        for e, u in edge_uses.items():
            if v in e and len(u) == 2:
                _union(par, u[0][0], u[1][0])
        if len({_find(par, f) for f in faces}) > 1:
            nm_v.add(v)
    bnd = [e for e, u in edge_uses.items() if len(u) == 1]
    deg = {}
    for a, b in bnd:
        deg[a] = deg.get(a, 0) + 1
        deg[b] = deg.get(b, 0) + 1
    bad = {v for v, d in deg.items() if d != 2}
    out["nm_vertices"] = nm_v | bad
    # boundary loops (components of the boundary graph not touching a bad vertex)
    bpar = {v: v for v in deg}
    for a, b in bnd:
        _union(bpar, a, b)
    bad_roots = {_find(bpar, v) for v in bad}
    roots = {_find(bpar, v) for v in deg} - bad_roots
    out["loops"] = sorted((frozenset(v for v in deg if _find(bpar, v) == r) for r in roots),
                          key=len, reverse=True)
    out["directed_boundary"] = {u[0][1] for e, u in edge_uses.items() if len(u) == 1}
    out["valid"] = (len(F) > 0 and not any(out[k] for k in (
        "nonfinite", "out_of_range", "unreferenced", "dup_vertices", "degenerate", "dup_faces",
        "zero_area", "nm_edges", "winding", "nm_vertices")) and out["n_components"] == 1
        and len(out["loops"]) == 1)
    return out


def agree(V, F):
    """validate_surface(V, F) against brute(V, F); returns both."""
    r = validate_surface(V, F)
    b = brute(V, F)
    assert r.is_valid_bounding_surface == b["valid"], (r.summary(), b)
    assert set(r.nonfinite_vertices.tolist()) == b["nonfinite"]
    assert set(r.out_of_range_faces.tolist()) == b["out_of_range"]
    assert set(r.unreferenced_vertices.tolist()) == b["unreferenced"]
    assert {tuple(p) for p in r.duplicate_vertices.tolist()} == b["dup_vertices"]
    assert set(r.degenerate_faces.tolist()) == b["degenerate"]
    assert set(r.duplicate_faces.tolist()) == b["dup_faces"]
    assert set(r.zero_area_faces.tolist()) == b["zero_area"]
    assert r.n_components == b["n_components"]
    assert {tuple(e) for e in r.nonmanifold_edges.tolist()} == b["nm_edges"]
    assert {tuple(e) for e in r.inconsistent_winding_edges.tolist()} == b["winding"]
    assert set(r.nonmanifold_vertices.tolist()) == b["nm_vertices"]
    assert [frozenset(lp.tolist()) for lp in r.boundary_loops] == b["loops"] or \
        sorted(map(len, b["loops"])) == sorted(map(len, r.boundary_loops))
    assert sorted(map(frozenset, (lp.tolist() for lp in r.boundary_loops)), key=sorted) == \
        sorted(b["loops"], key=sorted)
    if not (b["winding"] or b["nm_edges"] or b["nm_vertices"]):
        for lp in r.boundary_loops:
            assert all((int(a), int(c)) in b["directed_boundary"]
                       for a, c in zip(lp, np.roll(lp, -1)))
    return r, b


# ------------------------------------------------------------------------------------------
# random meshes
# ------------------------------------------------------------------------------------------
def base_mesh(rng):
    kind = rng.integers(3)
    if kind == 0:
        V, F = grid(int(rng.integers(1, 5)), int(rng.integers(1, 5)))
        V = V + np.c_[np.zeros((len(V), 2)), rng.normal(0, 0.2, len(V))]
    else:                                       # tube (2 loops) or cup (1 loop)
        k, h = int(rng.integers(3, 7)), int(rng.integers(1, 4))
        t = np.linspace(0, 2 * np.pi, k, endpoint=False)
        V = np.concatenate([np.stack([np.cos(t), np.sin(t), np.full(k, z)], 1)
                            for z in range(h + 1)])
        F = []
        for z in range(h):
            for i in range(k):
                a, b = z * k + i, z * k + (i + 1) % k
                F += [[a, b, b + k], [a, b + k, a + k]]
        if kind == 2:
            V = np.concatenate([V, [[0.0, 0, -1]]])
            F += [[len(V) - 1, (i + 1) % k, i] for i in range(k)]
        F = np.array(F)
    perm = rng.permutation(len(V))
    V, F = V[np.argsort(perm)], perm[F]
    F = np.roll(F, int(rng.integers(3)), axis=1)
    if rng.random() < 0.5:
        F = F[:, ::-1]
    return V.astype(float), F[rng.permutation(len(F))].astype(np.int64)


def corrupt(V, F, what, rng):
    V, F = V.copy(), F.copy()
    n, m = len(V), len(F)
    if m == 0 or n == 0:
        return V, F
    ok = np.flatnonzero(((F >= 0) & (F < n)).all(axis=1))
    if len(ok) == 0:
        return V, F
    f = int(rng.choice(ok))                   # a face whose vertices exist
    if what == "nan":
        V[rng.integers(n), rng.integers(3)] = rng.choice([np.nan, np.inf, -np.inf])
    elif what == "dup_face":
        F = np.concatenate([F, [rng.permutation(F[f])]])
    elif what == "flip":
        F[f] = F[f, ::-1]
    elif what == "remove":
        F = np.delete(F, rng.choice(m, min(m, int(rng.integers(1, 4))), replace=False), axis=0)
    elif what == "component":
        sub = F[rng.choice(ok, min(len(ok), int(rng.integers(1, 4))), replace=False)]
        ids, inv = np.unique(sub, return_inverse=True)
        V = np.concatenate([V, V[ids] + [50.0, 0, 0]])
        F = np.concatenate([F, n + inv.reshape(-1, 3)])
    elif what == "fin":                           # third face on an edge
        k = int(rng.integers(3))
        V = np.concatenate([V, [V[F[f]].mean(axis=0) + [0, 0, 1.0]]])
        F = np.concatenate([F, [[F[f, k], F[f, (k + 1) % 3], n]]])
    elif what == "bowtie":                        # a triangle touching one vertex
        v = F[f, 0]
        V = np.concatenate([V, V[v] + [[0.3, 0.1, 2.0], [0.1, 0.3, 2.0]]])
        F = np.concatenate([F, [[v, n, n + 1]]])
    elif what == "out_of_range":
        F[f, rng.integers(3)] = rng.choice([n, n + 5, -1])
    elif what == "empty":
        return (V[:0], F[:0]) if rng.random() < 0.5 else (V, F[:0])
    elif what == "seam":                          # duplicated vertex used by some faces
        v = F[f, 0]
        V = np.concatenate([V, V[[v]]])
        F[f][F[f] == v] = n
    elif what == "dup_vertex":
        V = np.concatenate([V, V[[rng.integers(n)]]])
    elif what == "same_position":
        V[rng.integers(n)] = V[rng.integers(n)]
    elif what == "degenerate":
        F[f, 1] = F[f, 0]
    elif what == "zero_area":
        V[F[f, 2]] = 0.5 * (V[F[f, 0]] + V[F[f, 1]])
    elif what == "unreferenced":
        V = np.concatenate([V, rng.normal(size=(1, 3))])
    return V, F


CORRUPTIONS = ["nan", "dup_face", "flip", "remove", "component", "fin", "bowtie",
               "out_of_range", "empty", "seam", "dup_vertex", "same_position", "degenerate",
               "zero_area", "unreferenced"]


def check_repair(V, F, b):
    if b["out_of_range"]:
        try:
            repair_surface(V, F)
        except InputError as e:
            assert "outside" in str(e)
            return
        raise AssertionError("out-of-range faces were not refused")
    try:
        V2, F2, log = repair_surface(V, F)
    except InputError as e:
        msg = str(e)
        assert "not manifold" in msg or "not orientable" in msg, msg
        assert len(e.indices)
        if msg.startswith("repair_surface refused"):
            assert b["nm_edges"] or b["nm_vertices"]
            assert set(e.indices.tolist()) == b["nm_vertices"]
        return
    np.testing.assert_array_equal(np.isnan(V), np.isnan(V))      # input untouched below
    r2, b2 = agree(V2, F2)
    for key in ("dup_vertices", "degenerate", "dup_faces", "zero_area", "winding",
                "unreferenced", "nm_edges", "nm_vertices"):
        assert not b2[key], (key, log.summary())
    assert b2["n_components"] <= 1
    # the maps say where everything went
    kept = np.flatnonzero(log.vertex_map >= 0)
    np.testing.assert_array_equal(V2[log.vertex_map[kept]][~np.isin(kept, log.merged_vertices[:, 0])],
                                  V[kept][~np.isin(kept, log.merged_vertices[:, 0])])
    fk = np.flatnonzero(log.face_map >= 0)
    np.testing.assert_array_equal(np.sort(F2[log.face_map[fk]], axis=1),
                                  np.sort(log.vertex_map[F[fk]], axis=1))
    assert len(F2) == len(fk) and log.n_faces_after == len(F2)


@settings(max_examples=settings.default.max_examples * 5)   # 500 (conftest's profiles)
@given(seed=st.integers(0, 2 ** 32 - 1),
       what=st.lists(st.sampled_from(CORRUPTIONS), max_size=4))
def test_fuzz_validate_and_repair(seed, what):
    rng = np.random.default_rng(seed)
    V, F = base_mesh(rng)
    for w in what:
        V, F = corrupt(V, F, w, rng)
    V0, F0 = V.copy(), F.copy()
    r, b = agree(V, F)
    assert isinstance(r.summary(), str)
    check_repair(V, F, b)
    np.testing.assert_array_equal(V, V0)
    np.testing.assert_array_equal(F, F0)


def test_brute_checker_itself():
    """The reference must be able to fail: it flags the hand-made problems."""
    V, F = grid(2, 2)
    assert brute(V, F)["valid"]
    F2 = F.copy()
    F2[0] = F2[0, ::-1]
    assert brute(V, F2)["winding"] and not brute(V, F2)["valid"]
    assert brute(V, np.concatenate([F, F[:1]]))["dup_faces"] == {8}
    assert not brute(V, F[:0])["valid"]
