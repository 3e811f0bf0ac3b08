"""The one event-stepping engine of the delay equations: RK4 over the dense Hermite history.

A *model* is a module (or a module made for one bit-rock law) that defines the vector field,
the event functions and the transitions of a delay equation on the buffers below; the engine
is everything else, written once (``build(model, tag)`` compiles it for a model):

* classical RK4 on a global grid ``k h`` (results do not depend on how a run is cut into
  ``advance`` calls), cut at events, breaking points, ``t_end`` and the model's step limit;
  modes integrated in closed form (a stuck bit, Filippov sliding) bypass the stages;
* delayed values from the cubic Hermite history of the integrator's own nodes
  (:mod:`.hermite`), which the model reads in its field;
* events located by Illinois iteration on full RK4 steps (the state at the event has the
  method's order), a grazing search when the event function starts on its surface, the switch
  of mode at the current node when an event happens there (with the Zeno guard);
* breaking points: every derivative jump (events, t = 0) reappears in the delayed terms one
  delay later, level by level up to ``N_BP_LEVELS``; a bounded queue (part of the state) holds
  them. Two strategies, chosen by the model: *known* arrival times (a constant delay: the
  queue holds times t_b + k tau and the step is cut there before it is taken) or *located*
  arrivals (a state-dependent delay: the queue holds phases, and the delayed phase reaching one
  is an event without a mode change, located like the others);
* the recording stride, history compaction, the buffer statuses that let the Python driver
  flush, grow (within the memory budget, :mod:`.buffers`) and call again.

Buffers (C-contiguous numpy arrays, modified in place; their layout beyond the header is the
model's): HT (nodes' times), HY, HFM, HFP (values, left and right derivatives per node and
column), OUT (recorded nodes), EV (events), S (int64: the header ``S_*`` below, then the queue's
levels from ``S_BPL``), FS (float: the model's slots, then the queue's values from
``model.FS_BP``), P (float parameters and held inputs; ``model.P_H`` is the grid step).

The model's interface (attributes of the model module; functions are njit, called with the
buffers; y, f, aux are the model's own tuples: state, derivatives, auxiliary values such as the
delay): constants ``NC``, ``N_BP``, ``N_BP_LEVELS``, ``FS_BP``, ``P_H``, ``MAX_EVENTS``,
``KNOWN_BP``, ``GRAZING``, ``EVENT_ALWAYS``, ``PUSH_BP_AT_NODE_SWITCH``, ``RECORD_BP_NODES``;
functions ``node``, ``max_step``, ``closed``, ``closed_step``, ``rhs`` (the vector field at
a stage), ``axpy``, ``combine``, ``zero_f``, ``finish``, ``valid``, ``too_long``, ``check``,
``mode_event``, ``event_value``, ``event_tol``, ``switch_changes``, ``transition``,
``commit``, ``switch_at_node``, ``write_event``, ``record``, ``compact``, ``phase_event``
(queue value of a jump at a node), ``bp_next``, ``bp_arrived``, ``bp_carry``, ``bp_tol``,
``bp_dedupe``, and for located
arrivals ``delayed_phase`` and ``bp_guess``. :mod:`.axial_model` and :mod:`.coupled_model`
are the two models; docs/architecture.md says what each function must do.

The engine's functions below are templates (:func:`fmu_drill.jit.instantiate`): their global
``M`` is the model; :func:`build` makes and compiles one instance of each per model (tagged with
a hash of the sources it compiles) and sets ``M.advance`` and ``M.push_breaking_point``.
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import instantiate, njit
from .rootfind import illinois_point, illinois_update

# -- the integer state S: header shared by every model -------------------------------------
(S_MODE, S_N, S_HINT, S_STEPS, S_NREC, S_NEV, S_ZENO, S_STRIDE, S_SINCE, S_METHOD,
 S_NEVTOTAL, S_HALVINGS, S_NBP, S_BPHIT, S_BPDROP) = range(15)
S_BPL = 15  # the queue's levels: S[S_BPL:S_BPL + model.N_BP]

# -- statuses of advance -----------------------------------------------------------------
ST_DONE, ST_OUT_FULL, ST_EV_FULL, ST_HIST_FULL, ST_UNBOUNDED, ST_NO_ROOT, ST_ZENO = range(7)
ST_NO_HISTORY = ST_NO_ROOT  # (the axial model's name: a delayed value outside the history)

ZENO_LIMIT = 20  # events at one node in a row before the integration stops (status Zeno)

FLAGS = ("BREAKING_POINTS", "EVENT_ALWAYS", "GRAZING", "KNOWN_BP", "PUSH_BP_AT_NODE_SWITCH",
         "RECORD_BP_NODES")
"""The model's switches, bound as plain globals of each instance (:func:`build`): numba
prunes a branch on a global constant before it types the branch, not one on an attribute of
the model (``M.GRAZING``), so a model compiles only the parts of the engine it uses."""
BREAKING_POINTS = EVENT_ALWAYS = GRAZING = KNOWN_BP = False  # (bound per instance)
PUSH_BP_AT_NODE_SWITCH = RECORD_BP_NODES = False


@njit
def no_event():
    """The event type of a step that ends on no event (-1), typed int64: with a literal -1
    (at a call site, or as the first value of a variable) numba compiles the callee a
    second time for ``Literal[int](-1)``, while the variable's type is not yet inferred."""
    return np.int64(-1)


@njit


def compact_rows(HT, HY, HFM, HFP, k, n):
    """Move history rows [k, n) to [0, n - k) in place (all columns); return n - k."""
    m = n - k
    nc = HY.shape[1]
    for i in range(m):
        HT[i] = HT[k + i]
        for c in range(nc):
            HY[i, c] = HY[k + i, c]
            HFM[i, c] = HFM[k + i, c]
            HFP[i, c] = HFP[k + i, c]
    return m


@njit


def zeno_tick(S):
    """Count one more event at the current node; True when past ``ZENO_LIMIT``."""
    S[S_ZENO] += 1
    return S[S_ZENO] > ZENO_LIMIT


def sint_size(model) -> int:
    """Length of S for ``model``."""
    return S_BPL + model.N_BP


def fs_size(model) -> int:
    """Length of FS for ``model``."""
    return model.FS_BP + model.N_BP

M = None  # the model of an instance (see build); these are templates


# -- breaking-point queue ------------------------------------------------------------
def push_breaking_point(FS, S, xb, level):
    """Queue the derivative jump with queue value ``xb`` (a time or a phase) of level
    ``level``, in order. A value within ``bp_dedupe(xb)`` of a queued one keeps the lower
    level of the two. A full queue evicts its newest entry of the highest level above
    ``level``; if there is none the new point is dropped. Either way S[S_BPDROP] counts
    it."""
    nb = S[S_NBP]
    tol = M.bp_dedupe(xb)
    i = nb
    while i > 0 and FS[M.FS_BP + i - 1] > xb + tol:
        i -= 1
    if i > 0 and abs(FS[M.FS_BP + i - 1] - xb) <= tol:
        if level < S[S_BPL + i - 1]:
            S[S_BPL + i - 1] = level
        return
    if nb >= M.N_BP:
        j = -1
        for q in range(nb - 1, -1, -1):
            if S[S_BPL + q] > level and (j < 0 or S[S_BPL + q] > S[S_BPL + j]):
                j = q
        S[S_BPDROP] += 1
        if j < 0:
            return
        for q in range(j, nb - 1):
            FS[M.FS_BP + q] = FS[M.FS_BP + q + 1]
            S[S_BPL + q] = S[S_BPL + q + 1]
        nb -= 1
        if j < i:
            i -= 1
    for q in range(nb, i, -1):
        FS[M.FS_BP + q] = FS[M.FS_BP + q - 1]
        S[S_BPL + q] = S[S_BPL + q - 1]
    FS[M.FS_BP + i] = xb
    S[S_BPL + i] = level
    S[S_NBP] = nb + 1


def pop_breaking_point(FS, S):
    """Remove the first queued point; return (its value, its level)."""
    nb = S[S_NBP]
    v = FS[M.FS_BP]
    lev = S[S_BPL]
    for q in range(nb - 1):
        FS[M.FS_BP + q] = FS[M.FS_BP + q + 1]
        S[S_BPL + q] = S[S_BPL + q + 1]
    S[S_NBP] = nb - 1
    return v, lev


def reach(FS, S, t, y, P, carry):
    """Pop the points that the node (t, y) has reached; each of level k < M.N_BP_LEVELS
    makes this node a point of level k + 1 (its jump reappears one delay later). ``carry``
    (the model's ``bp_carry``: the node copies its history, e.g. the rock surface off
    bottom): a level-1 point keeps level 1."""
    while S[S_NBP] > 0 and M.bp_arrived(FS[M.FS_BP], t, y, P):
        v, lev = pop_breaking_point(FS, S)
        S[S_BPHIT] += 1
        if carry and lev == 1:
            push_breaking_point(FS, S, M.bp_next(v, t, y, P), np.int64(1))
        elif lev < M.N_BP_LEVELS:
            push_breaking_point(FS, S, M.bp_next(v, t, y, P), lev + 1)


# -- one step ------------------------------------------------------------------------
def step(mode, s, et, HT, HY, HFM, HFP, S, FS, P):
    """One step of length s from the last node in ``mode`` (``et``: the event type the
    step ends on, -1 for none; a model may snap the end state onto the event's surface).
    Returns (y, f, aux) at the end (left derivatives f)."""
    t, y0, f0, a0 = M.node(HT, HY, HFM, HFP, S, FS, P)
    if M.closed(mode):
        return M.closed_step(mode, s, et, t, y0, f0, a0, HT, HY, HFM, HFP, S, FS, P)
    hs = 0.5 * s
    # the three stages in one loop: one call site of the model's field (a model inlines it,
    # and each inlined copy is compiled anew: docs/architecture.md 3.1)
    k2 = k3 = k4 = f0
    a = a0
    for i in range(3):
        if i == 0:
            ts = t + hs
            yi = M.axpy(y0, hs, f0)
        elif i == 1:
            ts = t + hs
            yi = M.axpy(y0, hs, k2)
        else:
            ts = t + s
            yi = M.axpy(y0, s, k3)
        k, a = M.rhs(mode, ts, yi, a, i == 1, HT, HY, HFM, HFP, S, FS, P)
        if not M.valid(a):
            return y0, M.zero_f(f0), a
        if i == 0:
            k2 = k
        elif i == 1:
            k3 = k
        else:
            k4 = k
    ye = M.combine(y0, s, f0, k2, k3, k4)
    return M.finish(mode, s, et, t, y0, f0, ye, a, HT, HY, HFM, HFP, S, FS, P)


# -- events --------------------------------------------------------------------------
def locate(mode, method, et, sa, ea, sb, eb, HT, HY, HFM, HFP, S, FS, P):
    """Step length in (sa, sb] at which the event happens (Illinois on full RK4 steps);
    ea > 0 >= eb are the event values at sa and sb."""
    s = sb
    tol = M.event_tol(P)
    side = np.int64(0)  # (typed: see no_event)
    for _ in range(100):
        if eb - ea == 0.0:
            break
        sc = illinois_point(sa, ea, sb, eb)
        y, f, a = step(mode, sc, no_event(), HT, HY, HFM, HFP, S, FS, P)
        ec = M.event_value(et, mode, method, y, f, a, P)
        sa, ea, sb, eb, side = illinois_update(sa, ea, sb, eb, sc, ec, side)
        if abs(ec) < tol:
            return sc
        if sb - sa < 1e-15 * (1.0 + s):
            break
    return sb


def grazing(mode, method, et, s, e1, HT, HY, HFM, HFP, S, FS, P):
    """Event time when the event function starts at <= 0 (the node is on the surface).

    If the field leaves the surface into the admissible side and comes back within the
    step (a grazing return), the first return inside the step is located; if the
    function never becomes positive the event happens at the node itself (0). When the
    switch at the node would change nothing (the model's ``switch_changes``), an
    excursion shorter than s/8 is looked for on s/8 2^-j, j = 1..40, so that the return,
    not the node, is the event (else the switch repeats in place: Zeno)."""
    sprev = 0.0
    epos = 0.0
    for i in range(1, 9):
        sc = s * i / 8.0
        y, f, a = step(mode, sc, no_event(), HT, HY, HFM, HFP, S, FS, P)
        ec = M.event_value(et, mode, method, y, f, a, P) if i < 8 else e1
        if ec > 0.0:
            sprev = sc
            epos = ec
        elif sprev > 0.0:
            return locate(mode, method, et, sprev, epos, sc, ec, HT, HY, HFM, HFP, S,
                              FS, P)
        elif i == 1:
            t0, y0, f0, a0 = M.node(HT, HY, HFM, HFP, S, FS, P)
            if M.switch_changes(et, mode, method, y0, f0, a0, P):
                return 0.0
            sb = sc
            eb = ec
            for _ in range(40):
                sc = 0.5 * sb
                y, f, a = step(mode, sc, no_event(), HT, HY, HFM, HFP, S, FS, P)
                ec = M.event_value(et, mode, method, y, f, a, P)
                if ec > 0.0:
                    return locate(mode, method, et, sc, ec, sb, eb, HT, HY, HFM, HFP,
                                      S, FS, P)
                sb = sc
                eb = ec
            return 0.0
    return 0.0


def locate_bp(mode, xb, ea, sb, eb, y0, f0, r1, HT, HY, HFM, HFP, S, FS, P):
    """Step length in (0, sb] at which the delayed phase reaches ``xb`` (located
    arrivals): Illinois on full RK4 steps of xb - delayed_phase, with ea > 0 >= eb at 0
    and sb; the first trial is the model's ``bp_guess`` (states and derivatives at both
    ends of the full step, r1 = (y, f, aux) at sb). Returns (s, fresh, step result at s);
    fresh is False when the result is not that of s (then it is r1: the caller steps
    again)."""
    sa = 0.0
    t = HT[S[S_N] - 1]
    tol = M.bp_tol(xb)
    side = np.int64(0)  # (typed: see no_event)
    sc = M.bp_guess(xb, t, sb, y0, f0, r1[0], r1[1], P)
    for _ in range(60):
        if eb - ea == 0.0:
            break
        if sc <= sa or sc >= sb:
            sc = illinois_point(sa, ea, sb, eb)
        r = step(mode, sc, no_event(), HT, HY, HFM, HFP, S, FS, P)
        ec = xb - M.delayed_phase(t + sc, r[0], P)
        if abs(ec) < tol and M.valid(r[2]):
            return sc, True, r
        sa, ea, sb, eb, side = illinois_update(sa, ea, sb, eb, sc, ec, side)
        sc = -1.0
        if sb - sa < 1e-15 * (1.0 + sb):
            break
    return sb, False, r1


# -- the kernel ----------------------------------------------------------------------
def advance(t_end, HT, HY, HFM, HFP, OUT, EV, S, FS, P):  # noqa: C901 - the engine's loop
    """Integrate from the last history node to ``t_end``; returns a status ``ST_*``.

    The buffers are modified in place; the caller flushes OUT/EV, grows the history on
    ``ST_*_FULL`` and calls again.
    """
    method = S[S_METHOD]
    h0 = P[M.P_H]
    cap = HT.shape[0]
    while True:
        n = S[S_N]
        t = HT[n - 1]
        if t >= t_end - 1e-13 * (1.0 + abs(t_end)):
            return ST_DONE
        if S[S_NREC] >= OUT.shape[0] - 2:
            return ST_OUT_FULL
        if S[S_NEV] >= EV.shape[0] - 2:
            return ST_EV_FULL
        if n >= cap - 1:
            if not M.compact(HT, HY, HFM, HFP, S, FS, P) or S[S_N] >= cap - 8:
                return ST_HIST_FULL
            n = S[S_N]
        mode = S[S_MODE]
        t, y0, f0, a0 = M.node(HT, HY, HFM, HFP, S, FS, P)
        # step length: the global grid, the model's limit, breaking points, t_end
        tg = (math.floor(t / h0 + 1e-9) + 1.0) * h0
        te = min(tg, t + M.max_step(mode, method, t, y0, f0, a0, HT, HY, HFM, HFP, S, FS,
                                    P))
        if BREAKING_POINTS and KNOWN_BP and S[S_NBP] > 0 and FS[M.FS_BP] < te:
            te = FS[M.FS_BP]
        if t_end < te:
            te = t_end
        s = te - t
        if s <= 1e-13 * (1.0 + abs(t)):
            if (BREAKING_POINTS and KNOWN_BP and S[S_NBP] > 0
                    and FS[M.FS_BP] <= t + 1e-13 * (1.0 + abs(t))):
                v, lev = pop_breaking_point(FS, S)
                if lev < M.N_BP_LEVELS:
                    push_breaking_point(FS, S, M.bp_next(v, t, y0, P), lev + 1)
                continue
            s = 1e-13 * (1.0 + abs(t))
        r = step(mode, s, no_event(), HT, HY, HFM, HFP, S, FS, P)
        halv = 0
        while M.too_long(r[2]) and halv < 40:
            s *= 0.5
            halv += 1
            r = step(mode, s, no_event(), HT, HY, HFM, HFP, S, FS, P)
        S[S_HALVINGS] += halv
        status = M.check(r, P)
        if status != ST_DONE:
            return status
        # events
        jbest = -1
        etbest = no_event()
        sbest = s
        for j in range(M.MAX_EVENTS):
            et = M.mode_event(mode, method, j, P)
            if et < 0:
                break
            e1 = M.event_value(et, mode, method, r[0], r[1], r[2], P)
            if e1 <= 0.0:
                e0 = M.event_value(et, mode, method, y0, f0, a0, P)
                if e0 <= 0.0:
                    sj = 0.0
                    if GRAZING:
                        sj = grazing(mode, method, et, s, e1, HT, HY, HFM, HFP, S,
                                         FS, P)
                else:
                    sj = locate(mode, method, et, 0.0, e0, s, e1, HT, HY, HFM, HFP,
                                    S, FS, P)
                if jbest < 0 or sj < sbest:
                    jbest = j
                    etbest = et
                    sbest = sj
        # located breaking point: the delayed phase reaches the next queued jump
        sbp = -1.0
        fresh = False
        rbp = r
        if BREAKING_POINTS and not KNOWN_BP:
            xe = M.delayed_phase(t + s, r[0], P)
            if S[S_NBP] > 0 and FS[M.FS_BP] <= xe:
                xb = FS[M.FS_BP]
                e0 = xb - M.delayed_phase(t, y0, P)
                if e0 <= M.bp_tol(xb):
                    reach(FS, S, t, y0, P, M.bp_carry(mode))
                    continue
                sbp, fresh, rbp = locate_bp(mode, xb, e0, s, xb - xe, y0, f0, r, HT, HY,
                                                HFM, HFP, S, FS, P)
        evented = jbest >= 0 and not (sbp > 0.0 and sbp < sbest)
        if sbp > 0.0 and not evented:
            if fresh:
                r = rbp
            else:
                r = step(mode, sbp, no_event(), HT, HY, HFM, HFP, S, FS, P)
            if not M.valid(r[2]):
                return ST_NO_ROOT
            tnew = t + sbp
            new = mode
            M.commit(HT, HY, HFM, HFP, S, FS, P, tnew, r[0], r[1], r[0], r[1], r[2],
                     mode, mode)
        elif evented:
            if sbest <= 1e-13 * (1.0 + abs(t)):
                # event at the current node: switch mode in place
                if zeno_tick(S):
                    return ST_ZENO
                new = M.switch_at_node(etbest, mode, method, t, sbest, y0, f0, a0, HT, HY,
                                       HFM, HFP, EV, S, FS, P)
                if BREAKING_POINTS and PUSH_BP_AT_NODE_SWITCH:
                    push_breaking_point(FS, S, M.phase_event(t, y0, P), np.int64(1))
                S[S_MODE] = new
                if S[S_STRIDE] > 0:
                    if S[S_NREC] > 0 and OUT[S[S_NREC] - 1, 0] == t:
                        S[S_NREC] -= 1
                    M.record(OUT, S, HT, HY, HFM, HFP, FS, P, n - 1, new)
                continue
            r = step(mode, sbest, etbest, HT, HY, HFM, HFP, S, FS, P)
            if not M.valid(r[2]):
                return ST_NO_ROOT
            tnew = t + sbest
            new, yr, fr = M.transition(etbest, mode, method, tnew, r[0], r[1], r[2], HT,
                                       HY, HFM, HFP, S, FS, P)
            M.commit(HT, HY, HFM, HFP, S, FS, P, tnew, r[0], r[1], yr, fr, r[2], mode,
                     new)
            if EVENT_ALWAYS or new != mode:
                M.write_event(EV, S, tnew, mode, new, etbest, r[0], yr, r[2], P)
                S[S_MODE] = new
        else:
            tnew = t + s
            new = mode
            M.commit(HT, HY, HFM, HFP, S, FS, P, tnew, r[0], r[1], r[0], r[1], r[2],
                     mode, mode)
        if (BREAKING_POINTS and S[S_NBP] > 0
                and M.bp_arrived(FS[M.FS_BP], tnew, r[0], P)):
            reach(FS, S, tnew, r[0], P, M.bp_carry(new))
        if BREAKING_POINTS and evented and (EVENT_ALWAYS or new != mode):
            push_breaking_point(FS, S, M.phase_event(tnew, r[0], P), np.int64(1))
        S[S_ZENO] = 0
        S[S_STEPS] += 1
        stride = S[S_STRIDE]
        if stride > 0 and (RECORD_BP_NODES or not (sbp > 0.0 and not evented)):
            # (located breaking-point nodes are not recorded: the recorded nodes stay the
            # grid points and the events)
            S[S_SINCE] += 1
            if S[S_SINCE] >= stride or new != mode:
                M.record(OUT, S, HT, HY, HFM, HFP, FS, P, S[S_N] - 1, new)
                S[S_SINCE] = 0


ENGINE = ("push_breaking_point", "pop_breaking_point", "reach", "step", "locate", "grazing",
          "locate_bp", "advance")


def build(model, tag: str) -> dict:
    """Compile the engine for ``model`` (a module, see the module docstring): one instance of
    each template with ``M = model``, tagged ``tag`` (a hash of the sources it compiles).
    Sets ``model.advance`` (the kernel) and ``model.push_breaking_point``; returns the
    instance's namespace."""
    ns = dict(globals())
    ns["M"] = model
    ns.update({name: bool(getattr(model, name)) for name in FLAGS})
    ns["__name__"] = model.__name__
    for name in ENGINE:
        ns[name] = instantiate(globals()[name], ns, f"{model.__name__.rsplit('.', 1)[-1]}_{tag}")
    model.advance = ns["advance"]
    model.push_breaking_point = ns["push_breaking_point"]
    return ns
