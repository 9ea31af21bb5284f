"""The compiled event engine: the deciding satellites' new actions (:func:`start_actions`), the
event loop between two decisions (advances and the instants' images, closed windows, masked ends
scans and broadcasts in one call, :func:`run_to_event`), a broadcast (:func:`broadcast`), a
completed scan (:func:`complete_scan`, its ground track :func:`scan_ground_track`) and the deciding
satellites' observations
(:func:`observe_into`).

The engine's state travels as one :data:`EngineState` record of named records, each owned by the
object whose state it is and built by that object's ``kernel_rows()``: the episode's fixed data
(:data:`EpisodeRows`, the env's), the env's per-satellite decision arrays (:data:`EnvRows`), the
action table (:data:`tipcue.env.actions.ActionRows`), the reward ledger
(:data:`tipcue.mission.ledger.LedgerRows`), the known and imaged sets with their pending news
(:data:`tipcue.mission.comm.KnowledgeRows`), the upcoming lists
(:data:`tipcue.mission.upcoming.UpcomingRows`), the event log's buffers and fill counts
(:data:`tipcue.env.events.LogRows`), the attitude loop (:data:`tipcue.attitude._kernels.AttitudeLoop`)
and the loop's scratch space (:data:`LoopScratch`). The kernels write those arrays and counts in
place: nothing is copied back after a call. (NamedTuples of arrays: they pickle and need no compiled
class; each object keeps its arrays and hands out a record of them. The calls from Python pass the
whole record in one compiled box, :func:`engine_box`, made again only when a record changes.)

:func:`run_to_event` repeats: plan the advance (:func:`tipcue.env.actions._plan_advance`), step
the attitude (:func:`tipcue.attitude._kernels.advance_loop`, MuJoCo's C ``mj_step`` inside),
record the scanned instants, then handle the instant reached: images (the ledger's same-instant
split, :func:`tipcue.mission.ledger.record_images`; the imager's sets and news, its upcoming list,
the log), scanned instants, windows closed without an image, masked actions ending, completed
scans (:func:`complete_scan`: geometry, reveal, knowledge, first reveals, the log; with
``episode.loop_scans``, else the Python side completes them with the same kernel). It returns at
the first instant at which some satellite must decide, a scan completes that it leaves to the
Python side, or the clock event ``k_clock`` (a broadcast it cannot make, a frame, the episode's
end) comes, with the instant's own handling done; the rest of that instant is Python's. A broadcast it makes itself when nothing else happens at its instant (:func:`broadcast`:
the news, the upcoming lists, the give-ups) and runs on; the Python side calls the same
broadcast (:func:`broadcast`) for a broadcast at an instant it finishes. ``tests/test_eventlog_identity.py``
holds the loop to the episodes recorded before this was the only loop.

Statuses: :data:`AT_EVENT` (instant ``k`` handled, a scan left to Python completes there or it is ``k_clock``),
:data:`DECIDE` (instant ``k`` handled, only decisions are left of it; :data:`OBSERVED`: and the
deciding satellites observed, when asked), :data:`NEED_ROOM` (nothing done: the log or the
news buffers need room for one more instant's rows, ``S`` each; grow them and call again),
:data:`DIVERGED` (the attitude diverged after ``k - k_in`` steps; ``scratch.attitude_status[0]``
holds the attitude kernel's status).
"""

from __future__ import annotations

import collections
import math
from types import SimpleNamespace

import numba
import numpy as np
from numba.core import types as numba_types
from numba.experimental import structref
from numba.extending import overload

from ..attitude._kernels import MODE_NADIR, MODE_TARGET, N_REC, NEVER_STEP, O_ERR_NORM, O_SETTLED, R_ERR_NORM
from ..attitude._kernels import AttitudeLoop, advance_loop, body_frames
from ..attitude.shards import PARALLEL_MIN_SATELLITES
from ..mission.comm import N_BROADCASTS, N_IMAGED_NEWS, N_IN_FLIGHT, N_KNOWN_NEWS, KnowledgeRows, _deliver
from ..mission.comm import _deliver_arriving, _hear, _learn_ascending
from ..mission.ledger import LedgerRows, record_images
from ..mission.scanning import scanned_in_band
from ..mission.upcoming import UpcomingRows, _add, _apply_news, _remove, first_rows_into, remove_held
from ..orbit._compiled import hermite_state, hermite_weights, states_at_times
from ..orbit.constants import OMEGA_EARTH_RAD_S
from .actions import (
    _IDLE,
    _IMAGE,
    IMAGES_NOW,
    ActionRows,
    MASKED_ENDS,
    NEVER,
    SCAN_ACTIVE,
    SCAN_ENDS,
    WINDOW_CLOSED,
    _instant_flags,
    _plan_advance,
    _record_scanned,
    _start_image_row,
    _start_masked_row,
    _start_scan_row,
)
from .events import FAILED_ALREADY_IMAGED, FAILED_MASKED, FAILED_WINDOW_CLOSED, FAILURE_CODE, N_DECISIONS, N_FAILURES
from .events import N_IMAGES, N_SCANS, LogRows
from .observation import SlotSources, _observation_kernel

AT_EVENT, DECIDE, NEED_ROOM, DIVERGED, OBSERVED = 0, 1, 2, 3, 4
_WINDOW_CLOSED_CODE = FAILURE_CODE[FAILED_WINDOW_CLOSED]
_MASKED_CODE = FAILURE_CODE[FAILED_MASKED]
_ALREADY_IMAGED_CODE = FAILURE_CODE[FAILED_ALREADY_IMAGED]

#: The episode's fixed data: the control period ``tc`` [s]; the scan's phases ``warmup_k``,
#: ``active_k``, ``scan_duration_k`` [control periods] and nadir tolerance ``scan_tol_mrp``; the last
#: instant ``k_final``; the broadcast period ``k_comm`` (0: none) and who hears whom at each broadcast
#: ``link_plan [B or 1, S, S]`` (:func:`links_at`), or, with delayed delivery, at which broadcast each
#: receiver hears what each sender sent at each ``arrival [B, S, S]`` (int32, -1 never; else ``[0, 0,
#: 0]``) and the last of them ``last_arrival [B, S]``; the observation's columns ``obs_offsets``
#: (:attr:`tipcue.env.observation.ObsLayout.kernel_offsets`); whether the loop completes the scans
#: itself ``loop_scans`` (not with an observation builder's scan hook or oracle knowledge: the
#: Python side does); the target slots' sources (:data:`tipcue.env.observation.SlotSources`) and the
#: scans' data (:data:`ScanRows`).
EpisodeRows = collections.namedtuple(
    "EpisodeRows",
    "tc warmup_k active_k scan_duration_k scan_tol_mrp k_final k_comm link_plan arrival last_arrival obs_offsets "
    "loop_scans sources scan",
)
#: A completed scan's fixed data: the ephemeris' grid and step ``eph_grid``, ``eph_step_s`` and the
#: Earth angle at t = 0 ``theta0`` (the ground track, :func:`scan_ground_track`), the scan's radius as
#: a central angle ``lam`` [rad] and the chords that decide a pair at once or bound the candidates
#: ``chord_in``, ``chord_out``, the targets' :class:`tipcue.mission.scanning.ZIndex` (``z_u z_lon
#: z_appear z_band_start z_order``) and their unit vectors and appearance times ``u_ecef [T, 3]``,
#: ``appear_time_s [T]`` (:func:`tipcue.mission.scanning.scanned_in_band`).
ScanRows = collections.namedtuple(
    "ScanRows",
    "eph_grid eph_step_s theta0 lam chord_in chord_out z_u z_lon z_appear z_band_start z_order u_ecef appear_time_s",
)
#: The env's arrays the engine writes: ``deciding [S]``, ``last_decision_k [S]``, the observed slots'
#: window rows ``obs_rows [S, N]`` (-1: padded), each target's first imager ``first_imager [T]``, and
#: its first reveal's time and scanner ``first_reveal_s [T]`` (inf: none), ``first_scanner [T]``.
EnvRows = collections.namedtuple("EnvRows", "deciding last_decision_k obs_rows first_imager first_reveal_s first_scanner")
#: The loop's scratch space: room for the attitude record of one advance ``rec [R, S, N_REC]``
#: (longer advances allocate their own), ``stop_from [S]``, the action bits ``flags [S]`` (uint8)
#: and the attitude kernel's status ``attitude_status [1]``.
LoopScratch = collections.namedtuple("LoopScratch", "rec stop_from flags attitude_status")
#: Everything :func:`run_to_event` reads and writes.
EngineState = collections.namedtuple(
    "EngineState", "episode env actions ledger knowledge upcoming log attitude scratch"
)
#: Observation buffers: ``obs [S, D]`` (float32), ``mask [S, N + 1]`` (int8), and ``observe``: whether
#: a :data:`DECIDE` return fills the deciding satellites' rows (:data:`OBSERVED`).
ObserveRequest = collections.namedtuple("ObserveRequest", "observe obs mask")


# The calls from Python pass the whole state as one compiled box (:func:`engine_box`, a structref
# holding the :data:`EngineState`), which numba's dispatcher types and unboxes in about 1 us
# whatever the record holds; the 118 arrays and scalars of the records themselves, passed as tuples,
# cost it about 0.1 us each, some 12 us per call (two calls per step: about 0.2 s, a tenth, of the
# ~2 s a greedy 15-orbit Ring-6 episode spends outside MuJoCo). The box is made once per change of a
# record (a buffer's growth, a new episode) and holds the records' arrays themselves: the kernels
# write them in place.
def plain(state: EngineState) -> tuple:
    """``state`` as nested plain tuples, the form :func:`engine_box` takes (:func:`_named`)."""
    ep = state.episode
    return (tuple(ep[:-2]) + (tuple(ep.sources), tuple(ep.scan)),) + tuple(tuple(record) for record in state[1:])


@numba.njit(cache=True, nogil=True)
def _named(t):
    """The :data:`EngineState` of :func:`plain`'s tuples."""
    e = t[0]
    episode = EpisodeRows(e[0], e[1], e[2], e[3], e[4], e[5], e[6], e[7], e[8], e[9], e[10], e[11], SlotSources(*e[12]),
                          ScanRows(*e[13]))  # fmt: skip
    return EngineState(episode, EnvRows(*t[1]), ActionRows(*t[2]), LedgerRows(*t[3]), KnowledgeRows(*t[4]),
                       UpcomingRows(*t[5]), LogRows(*t[6]), AttitudeLoop(*t[7]), LoopScratch(*t[8]))  # fmt: skip


@structref.register
class EngineBoxType(numba_types.StructRef):
    """The compiled type of an :class:`EngineBox`: one field, ``state`` (an :data:`EngineState`)."""

    def preprocess_fields(self, fields):
        return tuple((name, numba_types.unliteral(typ)) for name, typ in fields)


class EngineBox(structref.StructRefProxy):
    """An :data:`EngineState` boxed for the compiled entries (:func:`engine_box`); opaque to Python."""


structref.define_boxing(EngineBoxType, EngineBox)


def _new_engine_box(state):
    """``state`` boxed: compiled, an :class:`EngineBox` (the overload below); as Python
    (``NUMBA_DISABLE_JIT=1``), a plain holder with the same ``state`` attribute."""
    return SimpleNamespace(state=state)


@overload(_new_engine_box)
def _new_engine_box_impl(state):
    box_type = EngineBoxType([("state", state)])

    def impl(state):
        box = structref.new(box_type)
        box.state = state
        return box

    return impl


@numba.njit(cache=True, nogil=True)
def _engine_box_of(state_tuples):
    return _new_engine_box(_named(state_tuples))


def engine_box(state: EngineState) -> EngineBox:
    """``state`` boxed for the compiled entries (:func:`run_to_event`, :func:`start_actions`,
    :func:`broadcast`, :func:`observe_into`, :func:`complete_scan`): the same arrays, not copies."""
    return _engine_box_of(plain(state))


@numba.njit(cache=True, nogil=True)
def _end_action(acts, deciding, s):
    acts.kind[s] = _IDLE
    acts.k_end[s] = NEVER
    deciding[s] = True


@numba.njit(cache=True, nogil=True)
def _log_row(floats, ints, counts, slot, t, i0, i1, i2):
    """A row ``(t, i0, i1, i2)`` of a log table with one float column and three int ones (its
    buffers ``floats``, ``ints``; ``counts[slot]`` its fill count)."""
    row = counts[slot]
    floats[row, 0] = t
    ints[row, 0] = i0
    ints[row, 1] = i1
    ints[row, 2] = i2
    counts[slot] = row + 1


@numba.njit(cache=True, nogil=True)
def _log_failure(log, t, s, target, code):
    """A failures row ``(t, s, target, code)``."""
    _log_row(log.failure_f, log.failure_i, log.counts, N_FAILURES, t, s, target, code)


@numba.njit(cache=True, nogil=True)
def _take_images(t, state, rewards):
    """The satellites with ``IMAGES_NOW`` take their image at ``t``, in satellite order: the ledger
    pays first images (:func:`record_images`); the imager's I_s and K_s take the target, its news is
    queued, its upcoming list drops it; the image is logged and the action ends."""
    acts, env, kn, log = state.actions, state.env, state.knowledge, state.log
    flags = state.scratch.flags
    n_sat = flags.size
    sats = np.empty(n_sat, dtype=np.intp)
    m = 0
    for s in range(n_sat):
        if flags[s] & IMAGES_NOW:
            sats[m] = s
            m += 1
    targets = np.empty(m, dtype=np.intp)
    for i in range(m):
        targets[i] = acts.target[sats[i]]
    paid = np.empty(m)
    first = np.empty(m, dtype=np.bool_)
    record_images(state.ledger, t, targets, paid, first)
    for i in range(m):
        s = sats[i]
        j = targets[i]
        rewards[s] += paid[i]
        if not kn.imaged[s, j]:
            if kn.learned_s.shape[0] > 0 and not kn.known[s, j]:
                kn.learned_s[s, j] = t
            kn.known[s, j] = True
            kn.imaged[s, j] = True
            e = kn.counts[N_IMAGED_NEWS]
            kn.imaged_sender[e] = s
            kn.imaged_target[e] = j
            kn.counts[N_IMAGED_NEWS] = e + 1
        if state.upcoming.row_of[s, j] >= 0:
            remove_held(state.upcoming, s, j)
        if first[i] and env.first_imager[j] < 0:
            env.first_imager[j] = s
        row = log.counts[N_IMAGES]
        log.image_f[row, 0] = t
        log.image_f[row, 1] = paid[i]
        log.image_i[row, 0] = s
        log.image_i[row, 1] = j
        log.image_i[row, 2] = 1 if first[i] else 0
        log.counts[N_IMAGES] = row + 1
    for i in range(m):
        _end_action(acts, env.deciding, sats[i])


@numba.njit(cache=True, nogil=True)
def broadcast(t, k, engine):
    """:func:`_broadcast` from Python (``engine``: :func:`engine_box`)."""
    return _broadcast(t, k, engine.state)


@numba.njit(cache=True, nogil=True)
def _broadcast(t, k, state):
    """The broadcast at instant ``k`` (time ``t``; the one implementation, for every communication
    model): every satellite's pending news (imaged, then known) reaches the satellites its row of
    the instant's links (:func:`links_at`; sender, receiver) marks; the upcoming lists take it;
    then the imaging satellites that now know their target imaged give up (a failures row each).
    Returns False, having changed nothing, when the lists might lack room for the news (grow them by
    the pending known news and call again) or the failures buffer lacks room for ``S`` rows."""
    acts, kn, up, log = state.actions, state.knowledge, state.upcoming, state.log
    ep = state.episode
    n_sat = acts.kind.size
    n_imaged, n_known = kn.counts[N_IMAGED_NEWS], kn.counts[N_KNOWN_NEWS]
    delayed = ep.arrival.shape[0] > 0
    n_flight = kn.counts[N_IN_FLIGHT]
    most = 0
    for r in range(n_sat):
        most = max(most, up.n[r])
    news_bound = n_known + (n_flight if delayed else 0)  # known entries that may reach one list
    if (min(most + news_bound, up.most_rows) > up.rows.shape[1] or log.counts[N_FAILURES] + n_sat > log.failure_f.shape[0]
            or (delayed and n_flight + n_imaged + n_known > kn.flight_sender.size)):  # fmt: skip
        return False
    kn.counts[N_BROADCASTS] += 1
    if delayed:
        _deliver_in_flight(t, k // ep.k_comm - 1, state)
    elif (n_imaged > 0 or n_known > 0) and n_sat >= PARALLEL_MIN_SATELLITES:
        _deliver_by_receiver(links_at(ep.link_plan, k, ep.k_comm), kn, n_imaged, n_known, state.upcoming, t)
        kn.counts[N_IMAGED_NEWS] = 0
        kn.counts[N_KNOWN_NEWS] = 0
    elif n_imaged > 0 or n_known > 0:
        links = links_at(ep.link_plan, k, ep.k_comm)
        learning = (kn.learned_s, t)
        img_off, img_t = _deliver(links, kn.known, kn.imaged, kn.imaged_sender[:n_imaged], kn.imaged_target[:n_imaged],
                                  True, learning)  # fmt: skip
        kn_off, kn_t = _deliver(links, kn.known, kn.imaged, kn.known_sender[:n_known], kn.known_target[:n_known], False,
                                learning)  # fmt: skip
        kn.counts[N_IMAGED_NEWS] = 0
        kn.counts[N_KNOWN_NEWS] = 0
        _apply_news(up, img_off, img_t, kn_off, kn_t, t)
    for s in range(n_sat):
        if acts.kind[s] == _IMAGE and kn.imaged[s, acts.target[s]]:
            _log_failure(log, t, s, acts.target[s], _ALREADY_IMAGED_CODE)
            _end_action(acts, state.env.deciding, s)
    return True


@numba.njit(cache=True, nogil=True)
def _by_target(sender, target, n):
    """The first ``n`` news entries grouped by target: ``(targets [U] ascending, offsets [U + 1],
    senders [n])``, target ``targets[u]``'s senders ``senders[offsets[u]:offsets[u + 1]]`` in the
    entries' order."""
    order = np.argsort(target[:n], kind="mergesort")
    senders = np.empty(n, dtype=np.intp)
    targets = np.empty(n, dtype=np.intp)
    offsets = np.zeros(n + 1, dtype=np.intp)
    u = -1
    for q in range(n):
        e = order[q]
        if u < 0 or target[e] != targets[u]:
            u += 1
            targets[u] = target[e]
            offsets[u] = q
        senders[q] = sender[e]
    offsets[u + 1] = n
    return targets[: u + 1], offsets[: u + 2], senders


@numba.njit(cache=True, nogil=True, parallel=True)
def _deliver_by_receiver(links, kn, n_imaged, n_known, up, t):
    """The delivery and the upcoming lists' update of a broadcast (:func:`_deliver`, then
    :func:`_apply_news`, room reserved) one receiver at a time, the receivers on numba's threads:
    each receiver's sets, learned times and list are its own; it hears the images, then the known
    targets, as there. The entries are grouped by target first, so that a receiver tests each news
    target once (the first sender that links to it delivers it; a target already in its set needs
    no test), not once per sender that reported it: at 10,000 satellites one broadcast after the first
    scans held 50,000 entries of a few thousand targets, and took 13.7 s entry by entry. Used from
    :data:`PARALLEL_MIN_SATELLITES` on."""
    learning = (kn.learned_s, t)
    img_targets, img_offsets, img_senders = _by_target(kn.imaged_sender, kn.imaged_target, n_imaged)
    kn_targets, kn_offsets, kn_senders = _by_target(kn.known_sender, kn.known_target, n_known)
    known, imaged = kn.known, kn.imaged
    for r in numba.prange(links.shape[0]):
        heard = np.empty(max(img_targets.size, kn_targets.size), dtype=np.intp)
        m = _hear_grouped(links, r, img_targets, img_offsets, img_senders, known, imaged, learning, True, heard)
        if m:
            _remove(up, r, heard[:m])  # ascending: the targets are
        m = _hear_grouped(links, r, kn_targets, kn_offsets, kn_senders, known, imaged, learning, False, heard)
        if m:
            _add(up, r, heard[:m], t)


@numba.njit(cache=True, nogil=True)
def _hear_grouped(links, r, targets, offsets, senders, known, imaged, learning, is_image, heard):
    """Receiver r hears each of the grouped news ``targets`` (:func:`_by_target`) that the first of its
    senders linking to r delivers (:func:`_hear`), unless r has it already (in I_r for an image, in
    K_r for a known target: then no link is tested); the news into ``heard``, returns their count."""
    m = 0
    for u in range(targets.size):
        j = targets[u]
        if imaged[r, j] if is_image else known[r, j]:
            continue
        for q in range(offsets[u], offsets[u + 1]):
            if links[senders[q], r]:
                m = _hear(known, imaged, learning, r, j, is_image, heard, m)
                break
    return m


@numba.njit(cache=True, nogil=True)
def _deliver_in_flight(t, b, state):
    """Delayed delivery at broadcast ``b``: the pending news leaves (in flight from ``b``), then every
    entry in flight reaches the receivers whose arrival broadcast is ``b`` (imaged, then known), the
    upcoming lists take it, and the entries with no arrival after ``b`` are dropped."""
    ep, kn = state.episode, state.knowledge
    n = kn.counts[N_IN_FLIGHT]
    for kind_image in (True, False):
        sender = kn.imaged_sender if kind_image else kn.known_sender
        target = kn.imaged_target if kind_image else kn.known_target
        for e in range(kn.counts[N_IMAGED_NEWS] if kind_image else kn.counts[N_KNOWN_NEWS]):
            kn.flight_sender[n] = sender[e]
            kn.flight_target[n] = target[e]
            kn.flight_sent_b[n] = b
            kn.flight_is_image[n] = kind_image
            n += 1
    kn.counts[N_IMAGED_NEWS] = 0
    kn.counts[N_KNOWN_NEWS] = 0
    flight = (kn.flight_sender, kn.flight_target, kn.flight_sent_b, kn.flight_is_image)
    learning = (kn.learned_s, t)
    img_off, img_t = _deliver_arriving(ep.arrival, b, kn.known, kn.imaged, flight, n, True, learning)
    kn_off, kn_t = _deliver_arriving(ep.arrival, b, kn.known, kn.imaged, flight, n, False, learning)
    kept = 0
    for e in range(n):
        if ep.last_arrival[kn.flight_sent_b[e], kn.flight_sender[e]] > b:
            kn.flight_sender[kept] = kn.flight_sender[e]
            kn.flight_target[kept] = kn.flight_target[e]
            kn.flight_sent_b[kept] = kn.flight_sent_b[e]
            kn.flight_is_image[kept] = kn.flight_is_image[e]
            kept += 1
    kn.counts[N_IN_FLIGHT] = kept
    _apply_news(state.upcoming, img_off, img_t, kn_off, kn_t, t)


@numba.njit(cache=True, nogil=True)
def links_at(link_plan, k, k_comm):
    """The links ``[S, S]`` of the broadcast at instant ``k``: ``link_plan [B, S, S]`` holds one per
    broadcast (the b-th at instant ``(b + 1) k_comm``), or one for all (``B = 1``)."""
    if link_plan.shape[0] == 1:
        return link_plan[0]
    return link_plan[k // k_comm - 1]


@numba.njit(cache=True, nogil=True)
def run_to_event(k, k_clock, k_att, loop_broadcasts, engine, rewards, request_tuple):
    """Advance from instant ``k`` (handled; the attitude's step ``k_att``) and handle the instants
    reached until an event (see the module's docstring); returns ``(k, status)``.

    With ``loop_broadcasts``, a broadcast instant before ``k_final`` that is ``k_clock`` and has no
    scan completion is handled here (:func:`broadcast`) and the loop goes on to the next one; else
    each broadcast instant is an event. With ``request_tuple`` an :data:`ObserveRequest` (a plain
    tuple) whose ``observe`` is true, a
    :data:`DECIDE` return has written the deciding satellites' rows of ``request.obs``,
    ``request.mask`` and ``env.obs_rows`` (:func:`observe_into`; Table 1 observations only) and
    returns :data:`OBSERVED`. ``engine`` is the :data:`EngineState` boxed (:func:`engine_box`)."""
    state = engine.state
    request = ObserveRequest(*request_tuple)
    ep, acts, env, kn, log, att, scratch = (state.episode, state.actions, state.env, state.knowledge, state.log,
                                            state.attitude, state.scratch)  # fmt: skip
    k_comm = ep.k_comm if loop_broadcasts else 0
    n_sat = acts.kind.size
    no_rec = np.zeros((0, n_sat, N_REC))
    settled = np.empty(n_sat, dtype=np.bool_)
    err_norm = np.empty((1, n_sat))
    flags, stop_from = scratch.flags, scratch.stop_from
    k_in = k
    while True:
        if (log.counts[N_IMAGES] + n_sat > log.image_f.shape[0] or log.counts[N_FAILURES] + n_sat > log.failure_f.shape[0]
                or log.counts[N_SCANS] + n_sat > log.scan_f.shape[0]
                or kn.counts[N_IMAGED_NEWS] + n_sat > kn.imaged_sender.size):  # fmt: skip
            return k, NEED_ROOM
        k_next, record = _plan_advance(acts, k, k_clock, ep.warmup_k, ep.active_k, NEVER_STEP, stop_from)
        n = k_next - k
        mode = 0
        for s in range(n_sat):
            if stop_from[s] != NEVER_STEP:
                mode = 1
        # Only the rows the attitude loop reaches are written and read: the scratch rows if enough.
        if not record:
            rec = no_rec
        elif n + 1 <= scratch.rec.shape[0]:
            rec = scratch.rec[: n + 1]
        else:
            rec = np.empty((n + 1, n_sat, N_REC))
        steps, status = advance_loop(att, k_att + (k - k_in), n, stop_from, mode, rec)
        if status != 0:
            scratch.attitude_status[0] = status
            return k + steps, DIVERGED
        if record and steps > 1:
            _record_scanned(acts, ep.warmup_k, ep.active_k, k + 1, rec[1:steps, :, R_ERR_NORM], ep.scan_tol_mrp)
        k += steps
        # The instant k.
        t = k * ep.tc
        for s in range(n_sat):
            settled[s] = att.out[s, O_SETTLED] > 0.5
        happening = _instant_flags(acts, settled, k, ep.warmup_k, ep.active_k, flags)
        if happening:
            if happening & IMAGES_NOW:
                _take_images(t, state, rewards)
            if happening & SCAN_ACTIVE:
                for s in range(n_sat):
                    err_norm[0, s] = att.out[s, O_ERR_NORM]
                _record_scanned(acts, ep.warmup_k, ep.active_k, k, err_norm, ep.scan_tol_mrp)
            if happening & WINDOW_CLOSED:
                for s in range(n_sat):
                    if flags[s] & WINDOW_CLOSED:
                        _log_failure(log, t, s, acts.target[s], _WINDOW_CLOSED_CODE)
                        _end_action(acts, env.deciding, s)
            if happening & MASKED_ENDS:
                for s in range(n_sat):
                    if flags[s] & MASKED_ENDS:
                        _end_action(acts, env.deciding, s)
            if happening & SCAN_ENDS and not (ep.loop_scans and _complete_scans(t, state)):
                return k, AT_EVENT  # the Python side completes the scans (all, or those left for room)
        if k >= k_clock:
            if not (k_comm > 0 and k < ep.k_final and k % k_comm == 0 and _broadcast(t, k, state)):
                return k, AT_EVENT
            k_clock = min(ep.k_final, (k // k_comm + 1) * k_comm)
        for s in range(n_sat):
            if env.deciding[s]:
                if request.observe:
                    _observe_deciding(k * ep.tc, state, request)
                    return k, OBSERVED
                return k, DECIDE


@numba.njit(cache=True, nogil=True)
def _observe_deciding(t, state, request):
    """The deciding satellites' rows of the ``request`` buffers and of ``env.obs_rows`` at ``t``."""
    env = state.env
    sats = np.flatnonzero(env.deciding)
    m = sats.size
    obs = np.zeros((m, request.obs.shape[1]), dtype=np.float32)
    mask = np.empty((m, request.mask.shape[1]), dtype=np.int8)
    rows = np.empty((m, env.obs_rows.shape[1]), dtype=np.intp)
    counts = np.empty(m, dtype=np.intp)
    _observe_into((obs, mask, rows, counts), sats, t, state)
    for i in range(m):
        request.obs[sats[i]] = obs[i]
        request.mask[sats[i]] = mask[i]
        env.obs_rows[sats[i]] = rows[i]


@numba.njit(cache=True, nogil=True)
def observe_into(out, sats, t, engine):
    """:func:`_observe_into` from Python (``engine``: :func:`engine_box`)."""
    _observe_into(out, sats, t, engine.state)


@numba.njit(cache=True, nogil=True)
def _observe_into(out, sats, t, state):
    """The Table 1 observations of satellites ``sats [M]`` at ``t`` into ``out = (obs [M, D]``
    (float32, zeroed; a plus block is left zero), ``mask [M, N + 1]``, the slots' window rows
    ``rows [M, N]`` (-1: padded), the upcoming lists' lengths ``counts [M])``: the upcoming lists'
    first N rows (:func:`first_rows_into`), the orbit there (the ephemeris' interpolant), the body
    frames from MuJoCo's state and :func:`tipcue.env.observation.build_observations`' kernel."""
    obs, mask, rows, counts = out
    att = state.attitude
    first_rows_into(state.upcoming, sats, t, rows, counts)
    n_all = att.eph.shape[2]
    r_all = np.empty((1, n_all, 3))
    v_all = np.empty((1, n_all, 3))
    times = np.full(1, t)
    states_at_times(att.eph, att.eph_h, times, r_all, v_all)
    m = sats.size
    r = np.empty((m, 3))
    v = np.empty((m, 3))
    for i in range(m):
        for c in range(3):
            r[i, c] = r_all[0, sats[i], c]
            v[i, c] = v_all[0, sats[i], c]
    dcm = np.empty((m, 3, 3))
    omega = np.empty((m, 3))
    body_frames(att.qpos, att.qvel, sats, dcm, omega)
    ep = state.episode
    _observation_kernel(obs, t, att.theta0 + OMEGA_EARTH_RAD_S * t, (r, v, dcm, omega), rows, ep.sources, ep.obs_offsets)
    n_slots = rows.shape[1]
    for i in range(m):
        for q in range(n_slots):
            mask[i, q] = 1 if rows[i, q] >= 0 else 0
        mask[i, n_slots] = 1


@numba.njit(cache=True, nogil=True)
def start_actions(sats, actions, k, engine):
    """Satellites ``sats [M]`` (ascending) start ``actions [M]`` (checked) at instant ``k``: a scan
    (action N) points at nadir; image action i its observed slot's target (the window of
    ``env.obs_rows[s, i]``, from its first instant after ``k``) or, for a padded slot (row -1), the
    masked action, logged as failed; each decision is logged. The log's buffers need room for ``M``
    rows (decisions, failures); returns whether a pointing reference changed. ``engine``: the
    :data:`EngineState` boxed (:func:`engine_box`)."""
    state = engine.state
    ep, acts, env, log, att = state.episode, state.actions, state.env, state.log, state.attitude
    src = ep.sources
    tc = ep.tc
    n_obs = env.obs_rows.shape[1]
    t = k * tc
    changed = False
    for i in range(sats.size):
        s = sats[i]
        a = actions[i]
        env.deciding[s] = False
        env.last_decision_k[s] = k
        target = -1
        if a == n_obs:
            _start_scan_row(acts, s, k, ep.scan_duration_k)
            att.modes[s] = MODE_NADIR
            changed = True
        else:
            row = env.obs_rows[s, a]
            if row < 0:
                _start_masked_row(acts, s, k)
                _log_failure(log, t, s, -1, _MASKED_CODE)
            else:
                target = src.window_target[row]
                k_first = max(k + 1, int(math.ceil(src.window_t_open_s[row] / tc - 1e-9)))
                k_last = int(math.floor(src.window_t_close_s[row] / tc + 1e-9))
                _start_image_row(acts, s, k, target, k_first, k_last)
                att.modes[s] = MODE_TARGET
                for c in range(3):
                    att.target_ecef[s, c] = src.target_ecef_m[target, c]
                changed = True
        _log_row(log.decision_f, log.decision_i, log.counts, N_DECISIONS, t, s, a, target)
    return changed


@numba.njit(cache=True, nogil=True)
def scan_ground_track(eph_grid, eph_step_s, t_s, sat, theta0, r_ecef_out):
    """Satellite ``sat``'s position at the times ``t_s [K]`` in the Earth-fixed frame, into
    ``r_ecef_out [K, 3]``: the ephemeris' interpolant (:meth:`Ephemeris.states_at`'s, per instant)
    rotated by the Earth angle ``theta0 + omega_E t`` (:func:`tipcue.orbit.eci_to_ecef`'s rotation)."""
    w = np.empty(12)
    rv = np.empty(6)
    n_grid = eph_grid.shape[1]
    for i in range(t_s.size):
        kg = hermite_weights(eph_step_s, n_grid, t_s[i], w)
        hermite_state(eph_grid, eph_step_s, kg, w, sat, rv)
        th = theta0 + OMEGA_EARTH_RAD_S * t_s[i]
        c = math.cos(th)
        sn = math.sin(th)
        r_ecef_out[i, 0] = c * rv[0] + sn * rv[1]
        r_ecef_out[i, 1] = -sn * rv[0] + c * rv[1]
        r_ecef_out[i, 2] = rv[2]


@numba.njit(cache=True, nogil=True)
def _complete_scans(t, state):
    """The scans that end at ``t`` (``SCAN_ENDS`` in the action bits), in satellite order: each
    completed (:func:`_complete_scan`), its action ended and its bit cleared. Returns False at the
    first that lacks room (its news, its upcoming list): it and the later ones are left, bits set, to
    the Python side, which grows the buffers and completes them with the same kernel."""
    acts, env, flags = state.actions, state.env, state.scratch.flags
    for s in range(flags.size):
        if flags[s] & SCAN_ENDS:
            if _complete_scan(t, s, state) >= 0:
                return False
            _end_action(acts, env.deciding, s)
            flags[s] ^= SCAN_ENDS  # set: cleared
    return True


@numba.njit(cache=True, nogil=True)
def complete_scan(t, s, engine):
    """:func:`_complete_scan` from Python (``engine``: :func:`engine_box`)."""
    return _complete_scan(t, s, engine.state)


@numba.njit(cache=True, nogil=True)
def _complete_scan(t, s, state):
    """Satellite ``s``'s scan completes at ``t`` (the one implementation of the rule): the targets
    within the scan's radius of its ground track at a scanned instant, appeared by then
    (:func:`scan_reveal`), join K_s; those new to it are queued as news and enter its upcoming list;
    the ones nobody had revealed before record ``t`` and ``s`` as their first reveal; the scan is
    logged (start, end, satellite, scanned instants, revealed, new). The action is not ended here.
    Returns -1, or, having changed nothing, the number of revealed targets the news buffer and the
    upcoming lists need room for (grow them by as much and call again)."""
    acts, env, kn, up, log = state.actions, state.env, state.knowledge, state.upcoming, state.log
    tc = state.episode.tc
    revealed = scan_reveal(state.episode.scan, acts.scanned_k[s, : acts.n_scanned[s]], tc, s)
    n_news = kn.counts[N_KNOWN_NEWS]
    if (n_news + revealed.size > kn.known_sender.size
            or min(up.n[s] + revealed.size, up.most_rows) > up.rows.shape[1]):  # fmt: skip
        return revealed.size
    new = np.empty(revealed.size, dtype=np.intp)
    m = _learn_ascending(kn.known, kn.learned_s, s, revealed, new, t)  # revealed: ascending and unique
    for i in range(m):
        kn.known_sender[n_news + i] = s
        kn.known_target[n_news + i] = new[i]
    kn.counts[N_KNOWN_NEWS] = n_news + m
    if m:
        _add(up, s, new[:m], t)  # room checked above: the list grows by at most m rows
    for i in range(m):
        j = new[i]
        if not np.isfinite(env.first_reveal_s[j]):
            env.first_reveal_s[j] = t
            env.first_scanner[j] = s
    row = log.counts[N_SCANS]
    log.scan_f[row, 0] = acts.k_start[s] * tc
    log.scan_f[row, 1] = t
    log.scan_i[row, 0] = s
    log.scan_i[row, 1] = acts.n_scanned[s]
    log.scan_i[row, 2] = revealed.size
    log.scan_i[row, 3] = m
    log.scan_i[row, 4] = 1  # complete
    log.counts[N_SCANS] = row + 1
    return -1


@numba.njit(cache=True, nogil=True)
def scan_reveal(scan, scanned_k, tc, s):
    """The targets satellite ``s`` reveals (ascending) having scanned at the instants ``scanned_k``
    (control periods ``tc`` [s]): its ground track there (:func:`scan_ground_track`), as unit vectors,
    against the targets (:func:`tipcue.mission.scanning.scanned_in_band`; ``scan``: :data:`ScanRows`)."""
    n_k = scanned_k.size
    if n_k == 0:
        return np.zeros(0, dtype=np.intp)
    t_seen = np.empty(n_k)
    for i in range(n_k):
        t_seen[i] = scanned_k[i] * tc
    p = np.empty((n_k, 3))
    scan_ground_track(scan.eph_grid, scan.eph_step_s, t_seen, s, scan.theta0, p)
    for i in range(n_k):
        norm = math.sqrt(p[i, 0] * p[i, 0] + p[i, 1] * p[i, 1] + p[i, 2] * p[i, 2])
        for c in range(3):
            p[i, c] = p[i, c] / norm
    return scanned_in_band(scan.z_u, scan.z_appear, scan.z_lon, scan.z_band_start, scan.z_order, scan.u_ecef,
                           scan.appear_time_s, p, t_seen, scan.chord_in, scan.chord_out, scan.lam)  # fmt: skip
