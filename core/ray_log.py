"""The event log of one ray's trace: what the pixel inspector replays (Sect. 4).

:func:`core.intersect.trace_one` — the tracer itself, not a copy of it — appends an event at
each step of its nearest-first walk to an optional log carried in its scratch
(:class:`core.intersect.Scratch`): the nodes whose enclosure the ray is tested against, those
it enters or skips (they begin beyond the best hit), each Newton run in a leaf with its start
from the leaf's parallelogram and every iterate, the one-root proof that settled the leaf
(``regular``, ``leaf_entry``, ``reach``: :mod:`core.ray_bounds`), and where none did, the
retry's sub-parts — each enclosed afresh (its interval box), excluded or iterated, proven
alone or split further — and the parts left unsettled. :func:`core.intersect.trace_logged`
runs it for one ray; :func:`replay` turns the rows into the walk the inspector draws.

A log is :class:`Log`: ``rows`` (n, :data:`FIELDS`) float64, one event a row — its kind, a
node (-1 where none: inside a Newton run or a retry), then up to :data:`VALUES` numbers whose
meaning each kind's constant states — and ``count`` (2,) int64: rows written, events dropped
because the log was full (then logging stops; nothing is written beyond ``rows``). The
tracer's own scratch carries ``None`` instead: :func:`event` and its kin are then compiled
to nothing (numba picks their body by the log's type), so the image's rays run the very code
they ran before the log existed; a log with no rows writes nothing either.

Examples
--------
>>> log = new_log(2)
>>> for node in (0, 1, 2):
...     event(log, TESTED, node, 0.5, 1.5, 1.0, 0.0)
>>> int(log.count[0]), int(log.count[1]), log.rows[1, :3].tolist()
(2, 1, [1.0, 1.0, 0.5])
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np
from numba import types
from numba.extending import overload

#: Nothing here allocates: compiled without numba's reference counting (as the tracer).
_JIT = {"cache": True, "error_model": "numpy", "_nrt": False}

#: Columns of a row: the event's kind, its node, then its values.
KIND, NODE = 0, 1
VALUES = 10
FIELDS = 2 + VALUES
#: Rows of the inspector's log: a grazing ray's retry, at most ``RETRY_BUDGET`` sub-parts of
#: ``3 max_iterations`` iterates each, fits many times over at the default settings.
ROWS = 1 << 16

# -- event kinds and their values ---------------------------------------------------------
#: A node's enclosure tested (:func:`core.intersect._enter`): t0, t1, passed (1.0: the ray
#: enters it within its range and before the best hit).
TESTED = 1
#: A node popped and entered: its range t0, t1 in the node.
ENTERED = 2
#: A node popped and skipped: its entry t, and the best hit's t it begins beyond.
SKIPPED = 3
#: A Newton run starts: its start u, v, t (node: the leaf; -1 in a retry's sub-part).
NEWTON = 4
#: One iterate evaluated (after any backtracking into the defined set): u, v, t, residual.
ITERATE = 5
#: The Newton run ends: converged (1.0 / 0.0), steps, then its last point u, v, t.
NEWTON_END = 6
#: A new best hit: t, u, v.
BEST = 7
#: How a leaf was settled (node: the leaf): one of the proofs below.
PROOF = 8
#: A retry's quarter that the ray misses by its parent's enclosure (no kernel call):
#: u_lo, u_hi, v_lo, v_hi.
SUB_MISSED = 9
#: A retry's sub-part popped beyond the best hit: u_lo, u_hi, v_lo, v_hi, its entry t.
SUB_SKIPPED = 10
#: A retry's sub-part enclosed afresh: u_lo, u_hi, v_lo, v_hi, then its interval box
#: x_lo, x_hi, y_lo, y_hi, z_lo, z_hi.
SUB = 11
#: What became of the sub-part last enclosed: a verdict below, its retry depth.
VERDICT = 12
#: A part left unsettled (a nearer root not ruled out there): u_lo, u_hi, v_lo, v_hi, and
#: why (a reason below).
UNSETTLED = 13

# -- how a leaf was settled (PROOF) ---------------------------------------------------------
#: The ray misses the leaf's parallelogram enclosure before the best hit: no Newton run.
EXCLUDED = 1
#: The root found lies in the leaf and is its only one (stored S_u, S_v regular).
REGULAR = 2
#: The leaf holds no point of the ray before the new best hit.
LEAF_ENTRY = 3
#: The root found lies beside the leaf, the only one of the widened region.
REACH = 4
#: No proof held: the leaf is split for this ray (its sub-parts follow).
RETRY = 5
#: No proof held and retries are off: the leaf stays unsettled.
UNPROVEN = 6
PROOFS = {EXCLUDED: "excluded", REGULAR: "regular", LEAF_ENTRY: "leaf_entry", REACH: "reach",
          RETRY: "retry", UNPROVEN: "unproven"}

# -- what became of a retry's sub-part (VERDICT) ------------------------------------------
#: Its enclosure is empty (no point of the surface is defined in it).
EMPTY = 1
#: The ray misses its mean value form, or its interval box, before the best hit.
MISSED_FORM = 2
MISSED_BOX = 3
#: Newton's root is its only one: by its own S_u, S_v (the root inside it), or by the
#: interval kernel over its Newton region (the root beside it).
ALONE_REGULAR = 4
ALONE_UNIQUE = 5
#: Split further (its quarters follow), or given up (left unsettled).
SPLIT = 6
GIVEN_UP = 7
VERDICTS = {EMPTY: "empty", MISSED_FORM: "missed (mean value form)",
            MISSED_BOX: "missed (box)", ALONE_REGULAR: "alone (regular)",
            ALONE_UNIQUE: "alone (unique)", SPLIT: "split", GIVEN_UP: "given up"}

# -- why a part stayed unsettled (UNSETTLED) -------------------------------------------------
#: The traversal stack was full; the retry stack was full or the part cannot be halved;
#: the retry reached its depth or budget; retries are off.
STACK_FULL = 1
NO_SPLIT = 2
LIMIT = 3
NO_RETRY = 4
REASONS = {STACK_FULL: "traversal stack full", NO_SPLIT: "cannot split further",
           LIMIT: "retry depth or budget reached", NO_RETRY: "retries off"}


class Log(NamedTuple):
    """An event log: ``rows`` (n, :data:`FIELDS`) and ``count`` = (rows written, events
    dropped). No rows: logging is off."""

    rows: np.ndarray
    count: np.ndarray


def new_log(rows: int) -> Log:
    """A log of ``rows`` rows."""
    return Log(np.zeros((int(rows), FIELDS)), np.zeros(2, np.int64))


@numba.njit(**_JIT)
def _row(log):
    """The row the next event goes to, or -1 (logging off, or the log full: then the event
    is counted as dropped)."""
    rows = log.rows.shape[0]
    if rows == 0:
        return -1
    n = log.count[0]
    if n >= rows:
        log.count[1] += 1
        return -1
    log.count[0] = n + 1
    return n


@numba.njit(**_JIT)
def _event(log, kind, node, a, b, c, d):
    n = _row(log)
    if n >= 0:
        r = log.rows
        r[n, KIND], r[n, NODE] = kind, node
        r[n, 2], r[n, 3], r[n, 4], r[n, 5] = a, b, c, d


@numba.njit(**_JIT)
def _event5(log, kind, node, a, b, c, d, e):
    n = _row(log)
    if n >= 0:
        r = log.rows
        r[n, KIND], r[n, NODE] = kind, node
        r[n, 2], r[n, 3], r[n, 4], r[n, 5], r[n, 6] = a, b, c, d, e


@numba.njit(**_JIT)
def _event_part(log, kind, a_lo, a_hi, c_lo, c_hi, box):
    n = _row(log)
    if n >= 0:
        r = log.rows
        r[n, KIND], r[n, NODE] = kind, -1.0
        r[n, 2], r[n, 3], r[n, 4], r[n, 5] = a_lo, a_hi, c_lo, c_hi
        for f in range(6):
            r[n, 6 + f] = box[f]


def event(log, kind, node, a, b, c, d):
    """Append an event with (up to) four values to ``log`` (None: nothing)."""
    if log is not None:
        _event(log, kind, node, a, b, c, d)


def event5(log, kind, node, a, b, c, d, e):
    """Append an event with five values to ``log`` (None: nothing)."""
    if log is not None:
        _event5(log, kind, node, a, b, c, d, e)


def event_part(log, kind, a_lo, a_hi, c_lo, c_hi, box):
    """Append an event of a retry's sub-part [a_lo,a_hi]×[c_lo,c_hi] with its interval box
    (6 bounds) to ``log`` (None: nothing)."""
    if log is not None:
        _event_part(log, kind, a_lo, a_hi, c_lo, c_hi, box)


# In compiled code the log's type decides: no log (None), no code at all.
@overload(event, jit_options=_JIT)
def _event_typed(log, kind, node, a, b, c, d):
    if isinstance(log, types.NoneType):
        return lambda log, kind, node, a, b, c, d: None
    return lambda log, kind, node, a, b, c, d: _event(log, kind, node, a, b, c, d)


@overload(event5, jit_options=_JIT)
def _event5_typed(log, kind, node, a, b, c, d, e):
    if isinstance(log, types.NoneType):
        return lambda log, kind, node, a, b, c, d, e: None
    return lambda log, kind, node, a, b, c, d, e: _event5(log, kind, node, a, b, c, d, e)


@overload(event_part, jit_options=_JIT)
def _event_part_typed(log, kind, a_lo, a_hi, c_lo, c_hi, box):
    if isinstance(log, types.NoneType):
        return lambda log, kind, a_lo, a_hi, c_lo, c_hi, box: None
    return lambda log, kind, a_lo, a_hi, c_lo, c_hi, box: _event_part(
        log, kind, a_lo, a_hi, c_lo, c_hi, box)


def _leaf(node: int) -> dict:
    return {"node": node, "proof": None, "start": None, "path": [], "steps": 0,
            "converged": False, "best": False, "retry": []}


def _part(row) -> dict:
    return {"domain": tuple(float(x) for x in row[2:6]), "depth": None, "box": None,
            "verdict": None, "start": None, "path": [], "steps": 0, "converged": False,
            "best": False}


def replay(rows: np.ndarray, dropped: int = 0) -> dict:
    """The walk that the logged rows record, as the inspector draws it.

    Returns a dict:

    - ``visited``: node ids whose enclosure was tested, in order; ``entered``: those the
      ray entered; ``skipped``: those popped but beginning beyond the best hit;
    - ``leaves``: one per leaf visit, ``{"node", "proof", "start", "path", "steps",
      "converged", "best", "retry"}``: ``proof`` a name of :data:`PROOFS` (None where the
      trace stopped in the leaf), ``path`` the Newton iterates ``(u, v, t)`` from the
      parallelogram's start (empty where the leaf was excluded), ``steps`` the Newton steps
      counted, ``best`` whether it gave a new best hit, ``retry`` its sub-parts;
    - a sub-part: ``{"domain", "depth", "box", "verdict", "start", "path", "steps",
      "converged", "best"}``, ``box`` its interval box (3, 2) where it was enclosed (else
      None), ``verdict`` a name of :data:`VERDICTS`, or ``"missed"`` (by its parent's
      enclosure) or ``"beyond"`` (beyond the best hit);
    - ``unsettled``: ``{"domain", "reason"}`` per part left unsettled (:data:`REASONS`);
    - ``best``: the last best hit logged, ``(t, u, v)``, or None;
    - ``dropped``: events the full log left out (then the walk is cut short).

    Examples
    --------
    >>> log = new_log(8)
    >>> event(log, TESTED, 0, 1.0, 2.0, 1.0, 0.0)
    >>> event(log, ENTERED, 0, 1.0, 2.0, 0.0, 0.0)
    >>> event(log, NEWTON, 0, 0.5, 0.5, 1.2, 0.0)
    >>> event(log, ITERATE, -1, 0.5, 0.5, 1.2, 1e-3)
    >>> event5(log, NEWTON_END, -1, 1.0, 1.0, 0.51, 0.49, 1.25)
    >>> event(log, PROOF, 0, REGULAR, 0.0, 0.0, 0.0)
    >>> w = replay(log.rows[:log.count[0]])
    >>> w["visited"], w["leaves"][0]["proof"], len(w["leaves"][0]["path"])
    ([0], 'regular', 3)
    """
    out = {"visited": [], "entered": [], "skipped": [], "leaves": [], "unsettled": [],
           "best": None, "dropped": int(dropped)}
    leaf = None          # the leaf visit events belong to, until the walk moves on
    run = None           # the Newton run (a leaf's or a sub-part's) iterates belong to
    part = None          # the retry's sub-part last enclosed
    for row in np.asarray(rows, dtype=np.float64):
        kind, node = int(row[KIND]), int(row[NODE])
        a, b, c = float(row[2]), float(row[3]), float(row[4])
        if kind == TESTED:
            out["visited"].append(node)
            leaf = part = run = None
        elif kind == ENTERED:
            out["entered"].append(node)
            leaf = part = run = None
        elif kind == SKIPPED:
            out["skipped"].append(node)
            leaf = part = run = None
        elif kind == NEWTON:
            if node >= 0:
                leaf = _leaf(node)
                out["leaves"].append(leaf)
                run = leaf
            elif part is not None:
                run = part
            if run is not None:
                run["start"] = (a, b, c)
                run["path"] = [(a, b, c)]
        elif kind == ITERATE and run is not None:
            run["path"].append((a, b, c))
        elif kind == NEWTON_END and run is not None:
            run["converged"], run["steps"] = a == 1.0, int(b)
            end = (c, float(row[5]), float(row[6]))
            if run["path"][-1] != end:
                run["path"].append(end)
        elif kind == BEST:
            out["best"] = (a, b, c)
            if run is not None:
                run["best"] = True
        elif kind == PROOF:
            if leaf is None or leaf["node"] != node:     # settled without a Newton run
                leaf = _leaf(node)
                out["leaves"].append(leaf)
            leaf["proof"] = PROOFS.get(int(a))
            run = None
        elif kind in (SUB_MISSED, SUB_SKIPPED, SUB) and leaf is not None:
            p = _part(row)
            p["verdict"] = {SUB_MISSED: "missed", SUB_SKIPPED: "beyond"}.get(kind)
            if kind == SUB:
                p["box"] = np.asarray(row[6:12], dtype=np.float64).reshape(3, 2)
                part = p
            leaf["retry"].append(p)
            run = None
        elif kind == VERDICT and part is not None:
            part["verdict"] = VERDICTS.get(int(a))
            part["depth"] = int(b)
        elif kind == UNSETTLED:
            out["unsettled"].append({"domain": (a, b, c, float(row[5])),
                                     "reason": REASONS.get(int(row[6]))})
    return out
