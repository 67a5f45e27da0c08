"""Radio channel models: bursty loss, loss growing with distance, and line of sight.

Each model decides, for one copy of a message (sender → receiver at time ``t`` with both
positions), whether it is delivered, and counts attempts, deliveries and losses per reason.
They draw from the ``random.Random`` or ``numpy.random.Generator`` they are given, in call
order, so a run replays bit for bit; they combine with the engine's existing loss, range and
delay (the engine applies those first or after, as it likes).

* :class:`GilbertElliott` — two-state Markov chain per directed sender–receiver link
  (Gilbert 1960, "Capacity of a burst-noise channel", Bell Syst. Tech. J. 39(5); Elliott 1963,
  "Estimates of error rates for codes on burst-noise channels", BSTJ 42(5)).
* :class:`PathLoss` — log-distance path loss with log-normal shadowing (Rappaport, *Wireless
  Communications*, 2nd ed., §4.9–4.11).
* :class:`LineOfSight` — delivered iff the segment between the robots crosses no occupied
  cell of the map's floor plan (MAGESim's ``check_los`` in ``src/utils/los_checker.jl`` does
  the same on its grid maps; the paper names range and line of sight as the limits it had
  in mind).

See docs/realism.md for the parameter tables and their sources.
"""

from __future__ import annotations

import math
import random
from abc import ABC, abstractmethod
from collections import Counter, OrderedDict
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator
from scipy.ndimage import distance_transform_cdt

from mrpatrol.errors import ConfigError

__all__ = ["CHANNELS", "Channel", "GilbertElliott", "GilbertElliottParams", "LineOfSight",
           "LineOfSightParams", "PathLoss", "PathLossParams", "make_channel", "supercover_cells",
           "supercover_many"]

Rng = random.Random | np.random.Generator
XY = Sequence[float]


def _parse(cls: type[BaseModel], values: dict | None, what: str) -> Any:
    try:
        return cls(**(values or {}))
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(x) for x in err["loc"]) or what
        raise ConfigError(f"{what} parameter {loc}: {err['msg']} "
                          f"(fields: {', '.join(cls.model_fields)})") from None


def _uniform(rng: Rng):
    """A no-argument function drawing U[0, 1) from either kind of generator."""
    return rng.random  # both random.Random.random() and Generator.random() take no argument


def _normal(rng: Rng):
    if isinstance(rng, np.random.Generator):
        return lambda s: float(rng.normal(0.0, s))
    return lambda s: rng.gauss(0.0, s)


class Channel(ABC):
    """A delivery decision per message copy, with counts.

    Attributes
    ----------
    sent, delivered : per-sender counts of copies decided and copies delivered.
    lost : ``Counter`` of lost copies by reason (a model's own reasons, e.g. ``"burst"``).
    """

    name: ClassVar[str] = ""

    def __init__(self, n_agents: int, rng: Rng) -> None:
        if n_agents < 1:
            raise ConfigError(f"a channel needs at least one robot, got {n_agents}")
        self.n = int(n_agents)
        self.rng = rng
        self.sent = np.zeros(self.n, dtype=np.int64)
        self.delivered = np.zeros(self.n, dtype=np.int64)
        self.lost: Counter[str] = Counter()

    def grow(self, n_agents: int) -> None:
        """Make room for robots that joined the run: ids up to ``n_agents - 1``.

        A joined robot starts with zero counts and links like the initial team's at the
        start of the run (a model with per-link state extends it too). No draw is
        made here: a join moves no draw of the model's stream. Never shrinks (a robot
        that fails keeps its id and counts).
        """
        n = int(n_agents)
        if n <= self.n:
            return
        self.sent = np.concatenate([self.sent, np.zeros(n - self.n, dtype=np.int64)])
        self.delivered = np.concatenate([self.delivered, np.zeros(n - self.n, dtype=np.int64)])
        self.n = n

    def deliver(self, sender: int, receiver: int, t: float, sender_xy: XY, receiver_xy: XY) -> bool:
        """Whether this copy reaches ``receiver``; counts it either way."""
        self.sent[sender] += 1
        reason = self._lost_reason(sender, receiver, t, sender_xy, receiver_xy)
        if reason is None:
            self.delivered[sender] += 1
            return True
        self.lost[reason] += 1
        return False

    def deliver_many(self, sender: int, receivers: Sequence[int], t: float, sender_xy: XY,
                     receivers_xy: np.ndarray) -> np.ndarray:
        """:meth:`deliver` for one broadcast to several receivers: a bool array, in order.

        Same decisions and draws as calling :meth:`deliver` per receiver in that order;
        models with a faster batch path override it.
        """
        return np.array([self.deliver(sender, r, t, sender_xy, rxy)
                         for r, rxy in zip(receivers, np.asarray(receivers_xy).reshape(-1, 2), strict=True)],
                        dtype=bool)

    @abstractmethod
    def _lost_reason(self, sender: int, receiver: int, t: float, sxy: XY, rxy: XY) -> str | None:
        """None if delivered, else the reason it was lost."""

    def stats(self) -> dict[str, Any]:
        """``{"model", "sent", "delivered", "lost": {reason: n}}`` totals, JSON-ready."""
        return {"model": self.name, "sent": int(self.sent.sum()), "delivered": int(self.delivered.sum()),
                "lost": {k: int(v) for k, v in sorted(self.lost.items())}}


# ------------------------------------------------------------------ Gilbert–Elliott
class GilbertElliottParams(BaseModel):
    """Two-state channel: P(good→bad), P(bad→good) per message, loss probability per state.

    Defaults: a bad state entered on 10 % of messages and left on 40 % (mean burst 2.5
    messages, 20 % loss on average, lag-1 loss correlation 0.5) with Gilbert's original
    choice of a loss-free good state and (here) a fully lossy bad state. patrolling_zoo
    (``patrolling_zoo/env/communication_model.py``, ``Gil_el_model``) uses P(g→b) = 0.3,
    P(b→g) = 0.7 with the same 0/1 losses: 30 % loss but 1 − 0.3 − 0.7 = 0 correlation, i.e.
    not bursty at all, so those values are not the default.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    p_gb: float = Field(0.1, ge=0, le=1, description="P(good → bad) per message on the link")
    p_bg: float = Field(0.4, ge=0, le=1, description="P(bad → good) per message on the link")
    loss_good: float = Field(0.0, ge=0, le=1, description="loss probability in the good state (1 − k)")
    loss_bad: float = Field(1.0, ge=0, le=1, description="loss probability in the bad state (1 − h)")

    @model_validator(mode="after")
    def _ergodic(self) -> GilbertElliottParams:
        if self.p_gb + self.p_bg == 0:
            raise ValueError("p_gb and p_bg cannot both be 0 (the chain would never move)")
        return self

    @property
    def stationary_bad(self) -> float:
        """π_b = p_gb / (p_gb + p_bg)."""
        return self.p_gb / (self.p_gb + self.p_bg)

    @property
    def loss_rate(self) -> float:
        """Long-run loss probability π_b·l_b + π_g·l_g."""
        pb = self.stationary_bad
        return pb * self.loss_bad + (1 - pb) * self.loss_good

    @property
    def mean_burst(self) -> float:
        """Mean stay in the bad state, in messages: 1 / p_bg."""
        return math.inf if self.p_bg == 0 else 1.0 / self.p_bg

    @property
    def lag1_correlation(self) -> float:
        """Lag-1 autocorrelation of the loss indicator implied by the parameters."""
        pb = self.stationary_bad
        lam = 1.0 - self.p_gb - self.p_bg  # second eigenvalue of the chain
        var_state = (self.loss_bad - self.loss_good) ** 2 * pb * (1 - pb)
        var = self.loss_rate * (1 - self.loss_rate)
        return 0.0 if var == 0 else lam * var_state / var


class GilbertElliott(Channel):
    """Bursty loss: an independent good/bad Markov chain on each directed link.

    Time base (a choice): the chain moves one step per message on its link, as in Gilbert's
    per-symbol chain and patrolling_zoo's per-call update, so bursts are counted in messages.
    A link starts in a state drawn from the stationary distribution the first time it is
    used, so the loss rate is the stationary one from the first message. Per message: the
    loss is drawn for the current state, then the state steps. The links of a robot that
    joins (:meth:`grow`) start the same way: unused, their first state drawn from the
    stationary distribution, from the same stream, when a copy first crosses them.
    (patrolling_zoo keeps one state per *receiver*; per link is the usual radio reading,
    where each pair of robots has its own fading.)
    """

    name = "gilbert_elliott"

    def __init__(self, n_agents: int, rng: Rng, params: GilbertElliottParams | None = None) -> None:
        super().__init__(n_agents, rng)
        self.params = params or GilbertElliottParams()
        self.state = np.full((self.n, self.n), -1, dtype=np.int8)  # -1 unused, 0 good, 1 bad
        self._u = _uniform(rng)

    def grow(self, n_agents: int) -> None:
        """:meth:`Channel.grow`; the joiners' links start unused (−1), like the initial team's."""
        old = self.n
        super().grow(n_agents)
        if self.n > old:
            state = np.full((self.n, self.n), -1, dtype=np.int8)
            state[:old, :old] = self.state
            self.state = state

    def _lost_reason(self, sender: int, receiver: int, t: float, sxy: XY, rxy: XY) -> str | None:
        p = self.params
        u = self._u
        s = int(self.state[sender, receiver])
        if s < 0:
            s = 1 if u() < p.stationary_bad else 0
        lost = u() < (p.loss_bad if s else p.loss_good)
        self.state[sender, receiver] = (0 if u() < p.p_bg else 1) if s else (1 if u() < p.p_gb else 0)
        return ("burst" if s else "good_state") if lost else None


# ------------------------------------------------------------------ path loss
class PathLossParams(BaseModel):
    """Log-distance path loss: P_rx = P_tx − PL(d0) − 10·n·log10(d/d0) + X_σ, X_σ ~ N(0, σ²) dB.

    Delivered when P_rx ≥ the receiver sensitivity. Defaults (2.4 GHz Wi-Fi in an office):
    P_tx 20 dBm (100 mW, the EIRP limit of ETSI EN 300 328 for 2.4 GHz); PL(d0) the Friis
    free-space loss at d0 = 1 m, 20·log10(4π·d0·f/c) = 40.05 dB at 2.4 GHz; n = 3.0 and
    σ = 7 dB ("office, hard partition", Rappaport Table 4.6, indoor n 1.6–3.3, σ 3–14 dB);
    sensitivity −82 dBm (IEEE 802.11 minimum sensitivity at 6 Mb/s, 20 MHz OFDM). The median
    range is then d0·10^((P_tx − PL(d0) − S)/(10 n)) ≈ 116 m. patrolling_zoo's path-loss
    model (``communication_model.py``) uses P_tx 30, n = 3, sensitivity −65, no PL(d0) and no
    shadowing.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    tx_power_dbm: float = Field(20.0, description="transmit power, dBm")
    frequency_hz: float = Field(2.4e9, gt=0, description="carrier, Hz (for the Friis PL(d0))")
    d0: float = Field(1.0, gt=0, description="reference distance, m")
    pl_d0_db: float | None = Field(None, description="loss at d0, dB; None = Friis free space")
    exponent: float = Field(3.0, gt=0, description="path-loss exponent n")
    shadowing_sigma_db: float = Field(7.0, ge=0, description="σ of the log-normal shadowing, dB")
    sensitivity_dbm: float = Field(-82.0, description="receiver sensitivity, dBm")

    @property
    def reference_loss_db(self) -> float:
        if self.pl_d0_db is not None:
            return self.pl_d0_db
        return 20.0 * math.log10(4.0 * math.pi * self.d0 * self.frequency_hz / 299_792_458.0)

    def mean_rx_dbm(self, d: float) -> float:
        """Median received power at ``d`` m (distances below d0 count as d0)."""
        return (self.tx_power_dbm - self.reference_loss_db
                - 10.0 * self.exponent * math.log10(max(d, self.d0) / self.d0))

    def delivery_probability(self, d: float) -> float:
        """P(P_rx ≥ sensitivity) = Φ((mean P_rx − S)/σ); a step at the median range if σ = 0."""
        margin = self.mean_rx_dbm(d) - self.sensitivity_dbm
        if self.shadowing_sigma_db == 0:
            return 1.0 if margin >= 0 else 0.0
        return 0.5 * math.erfc(-margin / (self.shadowing_sigma_db * math.sqrt(2.0)))

    @property
    def median_range(self) -> float:
        """Distance at which half the messages arrive."""
        margin = self.tx_power_dbm - self.reference_loss_db - self.sensitivity_dbm
        return self.d0 * 10.0 ** (margin / (10.0 * self.exponent))


class PathLoss(Channel):
    """Delivery probability falling with distance; shadowing drawn independently per copy.

    Independent draws (a choice) make the model memoryless; real shadowing is correlated
    over metres, which :class:`GilbertElliott` can stand in for.
    """

    name = "path_loss"

    def __init__(self, n_agents: int, rng: Rng, params: PathLossParams | None = None) -> None:
        super().__init__(n_agents, rng)
        self.params = params or PathLossParams()
        self._normal = _normal(rng)

    def _lost_reason(self, sender: int, receiver: int, t: float, sxy: XY, rxy: XY) -> str | None:
        p = self.params
        d = math.hypot(rxy[0] - sxy[0], rxy[1] - sxy[1])
        rx = p.mean_rx_dbm(d)
        if p.shadowing_sigma_db > 0:
            rx += self._normal(p.shadowing_sigma_db)
        return None if rx >= p.sensitivity_dbm else "path_loss"


# ------------------------------------------------------------------ line of sight
def supercover_cells(u0: float, w0: float, u1: float, w1: float) -> tuple[np.ndarray, np.ndarray]:
    """Every grid cell the segment (u0, w0)–(u1, w1) touches, in unit-cell coordinates.

    Amanatides & Woo's traversal (1987, "A fast voxel traversal algorithm for ray tracing",
    Eurographics) visits the cells between successive crossings of the grid lines; here all
    crossings are computed at once (vectorised) and merged by their line parameter. When the
    segment passes exactly through a grid corner both side cells are added too (the
    *supercover*), so a diagonal gap between two wall pixels does not let a message through.
    Returns (columns, rows) of the cells: the start cell, the cells in the order the segment
    enters them, then the corner cells.
    """
    _, cols, rows = supercover_many(np.array([u0, w0]), np.array([[u1, w1]]))
    return cols, rows


def _ragged_lines(c0: np.ndarray, c1: np.ndarray, start: np.ndarray, d: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each segment i, the grid lines crossed on one axis: (segment id, line parameter t, step)."""
    n = np.abs(c1 - c0)
    n[d == 0] = 0
    total = int(n.sum())
    if total == 0:
        z = np.zeros(0)
        return z.astype(np.int64), z, z.astype(np.int64)
    seg = np.repeat(np.arange(n.size), n)
    k = np.arange(total) - np.repeat(np.cumsum(n) - n, n) + 1  # 1..n within each segment
    step = np.sign(d).astype(np.int64)[seg]
    lines = np.where(step > 0, c0[seg] + k, c0[seg] - k + 1)
    return seg, (lines - start[seg]) / d[seg], step


def supercover_many(p0: np.ndarray, p1: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`supercover_cells` for m segments at once: (segment id, column, row) of every cell.

    The same traversal, vectorised over segments so that a broadcast to many receivers costs
    a fixed number of array operations.
    """
    p0 = np.atleast_2d(np.asarray(p0, dtype=float))
    p1 = np.atleast_2d(np.asarray(p1, dtype=float))
    p0 = np.broadcast_to(p0, p1.shape)
    m = p1.shape[0]
    c0, r0 = np.floor(p0[:, 0]).astype(np.int64), np.floor(p0[:, 1]).astype(np.int64)
    c1, r1 = np.floor(p1[:, 0]).astype(np.int64), np.floor(p1[:, 1]).astype(np.int64)
    du, dw = p1[:, 0] - p0[:, 0], p1[:, 1] - p0[:, 1]
    su_seg, su_t, su_step = _ragged_lines(c0, c1, p0[:, 0], du)
    sw_seg, sw_t, sw_step = _ragged_lines(r0, r1, p0[:, 1], dw)
    seg = np.concatenate([su_seg, sw_seg])
    t = np.concatenate([su_t, sw_t])
    dc = np.concatenate([su_step, np.zeros(sw_step.size, np.int64)])
    dr = np.concatenate([np.zeros(su_step.size, np.int64), sw_step])
    order = np.lexsort((t, seg))
    seg, t, dc, dr = seg[order], t[order], dc[order], dr[order]
    # running cell per segment: start cell + cumulative steps within the segment
    counts = np.bincount(seg, minlength=m)
    first = np.cumsum(counts) - counts
    cs_c, cs_r = np.cumsum(dc), np.cumsum(dr)
    base_c = np.concatenate([[0], cs_c])[first]  # steps taken before each segment's first
    base_r = np.concatenate([[0], cs_r])[first]
    cols = c0[seg] + cs_c - base_c[seg]
    rows = r0[seg] + cs_r - base_r[seg]
    out_seg = [np.arange(m), seg]
    out_c = [c0, cols]
    out_r = [r0, rows]
    if seg.size > 1:
        same = (seg[1:] == seg[:-1]) & (np.diff(t) <= 1e-12) & ((dc[1:] != 0) != (dc[:-1] != 0))
        tie = np.flatnonzero(same)
        if tie.size:  # corner: cell before the pair + the second step only
            prev_c = cols[tie] - dc[tie]
            prev_r = rows[tie] - dr[tie]
            out_seg.append(seg[tie])
            out_c.append(prev_c + dc[tie + 1])
            out_r.append(prev_r + dr[tie + 1])
    return np.concatenate(out_seg), np.concatenate(out_c), np.concatenate(out_r)


def _touches(grid: np.ndarray, seg: np.ndarray, cols: np.ndarray, rows: np.ndarray, m: int) -> np.ndarray:
    """Per segment: whether any of its cells is True in ``grid`` (cells outside count False)."""
    h, w = grid.shape
    inside = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    out = np.zeros(m, dtype=bool)
    out[seg[inside][grid[rows[inside], cols[inside]]]] = True
    return out


class LineOfSightParams(BaseModel):
    """Which cells block: occupied ones (occupancy > the yaml's ``occupied_thresh``), and
    optionally the unknown ones between ``free_thresh`` and ``occupied_thresh``."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    block_unknown: bool = Field(False, description="unknown cells block too")
    sample_cells: float = Field(4.0, ge=0, description="spacing (cells) of the clearance pass; 0 = walk all")
    cache_size: int = Field(65536, ge=0, description="segments remembered (exact endpoints)")


class LineOfSight(Channel):
    """Delivered iff the straight segment between the two robots crosses no blocking cell.

    The blocking grid is computed once from the floor plan (map_server semantics, with
    ``negate``), flipped so that row 0 is the bottom of the map, and walked with
    :func:`supercover_cells` in the continuous cell coordinates of
    :meth:`FloorPlan.world_to_grid` (one transform, the floor-plan module's). Cells outside
    the image do not block. Segments are cached by their exact endpoints (messages go out
    from vertices, so many repeat).
    """

    name = "line_of_sight"

    def __init__(self, n_agents: int, rng: Rng, floorplan: Any,
                 params: LineOfSightParams | None = None) -> None:
        super().__init__(n_agents, rng)
        self.params = params or LineOfSightParams()
        self.floorplan = floorplan
        block = floorplan.occupied_mask()
        if self.params.block_unknown:
            block = ~floorplan.free_mask()
        self.block = np.ascontiguousarray(block[::-1])  # row j = j-th row from the bottom
        # clearance: chessboard distance (cells) from each cell to the nearest blocking one,
        # on a free margin so that samples just outside the image are covered as well
        h = self.params.sample_cells
        self._pad = pad = math.ceil(h) + 3
        free = np.ones((self.block.shape[0] + 2 * pad, self.block.shape[1] + 2 * pad), dtype=bool)
        free[pad:-pad, pad:-pad] = ~self.block
        self.clearance = (distance_transform_cdt(free, metric="chessboard").astype(np.int32)
                          if self.block.any() else np.full(free.shape, np.iinfo(np.int32).max, np.int32))
        self._cache: OrderedDict[tuple[float, float, float, float], bool] = OrderedDict()

    @classmethod
    def for_graph(cls, graph: Any, n_agents: int, rng: Rng,
                  params: LineOfSightParams | None = None) -> LineOfSight:
        """The model on the floor plan beside ``graph``'s file; ConfigError when it has none."""
        from mrpatrol.viz.floorplan import find_floorplan

        fp = find_floorplan(graph)
        if fp is None:
            src = graph.meta.get("path") or graph.name or "this map"
            raise ConfigError(f"comm 'line_of_sight' needs a floor plan (a map_server .yaml + .pgm named "
                              f"like the .graph) beside {src}; it has none: choose another comm model")
        return cls(n_agents, rng, fp, params)

    def visible(self, a: XY, b: XY) -> bool:
        """Whether the segment between metre points ``a`` and ``b`` crosses no blocking cell."""
        return bool(self.visible_many(a, np.asarray([b], dtype=float))[0])

    def visible_many(self, a: XY, bs: np.ndarray) -> np.ndarray:
        """:meth:`visible` from one point ``a`` to each row of ``bs`` (m, 2), in one batch."""
        bs = np.asarray(bs, dtype=float).reshape(-1, 2)
        ax, ay = float(a[0]), float(a[1])
        cache, size = self._cache, self.params.cache_size
        out = np.zeros(len(bs), dtype=bool)
        todo = []
        for i, (bx, by) in enumerate(bs.tolist()):
            hit = cache.get((ax, ay, bx, by)) if size else None
            if hit is None:
                todo.append(i)
            else:
                out[i] = hit
        if todo:
            g = self.floorplan.world_to_grid(np.vstack([[ax, ay], bs[todo]]))
            blocked = self._blocked(g[0], g[1:])
            out[todo] = ~blocked
            if size:
                for i, ok in zip(todo, (~blocked).tolist(), strict=True):
                    cache[(ax, ay, float(bs[i, 0]), float(bs[i, 1]))] = ok
                while len(cache) > size:
                    cache.popitem(last=False)
        return out

    def _blocked(self, a: np.ndarray, bs: np.ndarray) -> np.ndarray:
        """Per segment a → bs[i] (cell coordinates): does it touch a blocking cell?

        Clearance pass: cut each segment into pieces of at most ``sample_cells`` cells; every
        point of a piece lies within half a piece of one of its two ends, so the cells it
        touches are within ceil(h/2) + 1 (chessboard) of that end's cell, and a piece whose
        two ends both have a larger clearance cannot touch a wall. A sample on a blocking cell
        blocks its segment at once. Only the remaining pieces are walked cell by cell (the
        supercover of a segment is the union of its pieces').
        """
        m = len(bs)
        h = self.params.sample_cells
        if h <= 0:
            seg, cols, rows = supercover_many(a, bs)
            return _touches(self.block, seg, cols, rows, m)
        d = bs - a
        n = np.maximum(1, np.ceil(np.hypot(d[:, 0], d[:, 1]) / h)).astype(np.int64)
        seg = np.repeat(np.arange(m), n + 1)
        k = np.arange(seg.size) - np.repeat(np.cumsum(n + 1) - (n + 1), n + 1)
        pts = a + (k / n[seg])[:, None] * d[seg]
        ij = np.floor(pts).astype(np.int64) + self._pad
        hh, ww = self.clearance.shape
        inside = (ij[:, 1] >= 0) & (ij[:, 1] < hh) & (ij[:, 0] >= 0) & (ij[:, 0] < ww)
        clear = np.full(seg.size, np.iinfo(np.int32).max, dtype=np.int64)
        clear[inside] = self.clearance[ij[inside, 1], ij[inside, 0]]
        out = np.zeros(m, dtype=bool)
        out[seg[clear == 0]] = True  # a sample on a blocking cell: blocked, nothing to walk
        need = math.ceil(h / 2) + 2
        piece = np.flatnonzero(seg[1:] == seg[:-1])  # piece from sample i to i + 1
        unproven = piece[((clear[piece] < need) | (clear[piece + 1] < need)) & ~out[seg[piece]]]
        if unproven.size:
            pseg, cols, rows = supercover_many(pts[unproven], pts[unproven + 1])
            hit = _touches(self.block, pseg, cols, rows, unproven.size)
            out[seg[unproven[hit]]] = True
        return out

    def deliver_many(self, sender: int, receivers: Sequence[int], t: float, sender_xy: XY,
                     receivers_xy: np.ndarray) -> np.ndarray:
        ok = self.visible_many(sender_xy, receivers_xy)
        self.sent[sender] += len(ok)
        n_ok = int(ok.sum())
        self.delivered[sender] += n_ok
        if len(ok) - n_ok:
            self.lost["no_line_of_sight"] += len(ok) - n_ok
        return ok

    def _lost_reason(self, sender: int, receiver: int, t: float, sxy: XY, rxy: XY) -> str | None:
        return None if self.visible(sxy, rxy) else "no_line_of_sight"


# ------------------------------------------------------------------ registry
CHANNELS: dict[str, tuple[type[Channel], type[BaseModel]]] = {
    "gilbert_elliott": (GilbertElliott, GilbertElliottParams),
    "path_loss": (PathLoss, PathLossParams),
    "line_of_sight": (LineOfSight, LineOfSightParams),
}


def make_channel(name: str, n_agents: int, rng: Rng, graph: Any = None,
                 params: dict | None = None) -> Channel:
    """Build the channel model ``name`` with user ``params`` (validated; ConfigError if bad)."""
    if name not in CHANNELS:
        raise ConfigError(f"unknown comm model {name!r}; choose one of: {', '.join(CHANNELS)}")
    cls, pcls = CHANNELS[name]
    p = _parse(pcls, params, f"comm {name}")
    if cls is LineOfSight:
        if graph is None:
            raise ConfigError("comm 'line_of_sight' needs the map (graph) to find its floor plan")
        return LineOfSight.for_graph(graph, n_agents, rng, p)
    return cls(n_agents, rng, p)
