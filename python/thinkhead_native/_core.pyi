"""
thinkhead-native C++ kernels (private; use the thinkhead_native package)
"""
from __future__ import annotations
import numpy
import numpy.typing
import typing
__all__: list[str] = ['ContextCost', 'GeneratorOptions', 'GeneratorStream', 'SegmentIndex', 'Selection', 'SlidingWindowModel', 'Warp', 'blend', 'bounded_weights', 'fc_slopes', 'join_costs', 'min_jerk', 'min_jerk_lambda', 'output_frames', 'phone_names', 'quantise_costs', 'resampled_length', 'spline_at_times', 'spline_resample', 'spline_resample_batch', 'viterbi', 'warp']
class Selection:
    """
    How a piece's candidate is chosen: original (greedy), dp (Viterbi), kbest.
    
    Members:
    
      original
    
      dp
    
      kbest
    """
    __members__: typing.ClassVar[dict[str, Selection]]
    dp: typing.ClassVar[Selection]
    kbest: typing.ClassVar[Selection]
    original: typing.ClassVar[Selection]
    @typing.overload
    def __eq__(self, other: Selection) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: Selection) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class Warp:
    """
    Time warp onto the target boundaries: c0 piecewise linear, c1 monotone cubic.
    
    Members:
    
      c0
    
      c1
    """
    __members__: typing.ClassVar[dict[str, Warp]]
    c0: typing.ClassVar[Warp]
    c1: typing.ClassVar[Warp]
    @typing.overload
    def __eq__(self, other: Warp) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: Warp) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class ContextCost:
    """
    What the context cost compares: viseme (class match) or graded (articulatory distance).
    
    Members:
    
      viseme
    
      graded
    """
    __members__: typing.ClassVar[dict[str, ContextCost]]
    graded: typing.ClassVar[ContextCost]
    viseme: typing.ClassVar[ContextCost]
    @typing.overload
    def __eq__(self, other: ContextCost) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: ContextCost) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class GeneratorOptions:
    """
    The generator's options (cpp/generator_options.h): one definition, one set of defaults.
    
    GeneratorOptions(**fields): every field is a keyword; selection, warp and context_cost take the enum or its name. validate(rate=None) raises ValueError naming a field out of range.
    
    Fields (default):
      selection (kbest): candidate selection: original (greedy), dp (Viterbi), kbest (average)
      warp (c1): time warp: c0 piecewise linear, c1 monotone cubic
      k (20): kbest: candidates averaged (>= 1)
      cap (40): candidates kept per piece (>= 1)
      exact_tol (0.0): tolerance (s) of an exact onset-duration match (>= 0)
      tau (0.02): target cost scale (s, > 0)
      w_cont (1.0): original: continuity weight (>= 0)
      w_join (1.0): dp: join cost weight (>= 0)
      max_level (3): longest unit looked up: 3 triphones, 2 diphones, 1 monophones
      context_cost (graded): context cost table: viseme (class match) or graded (articulatory distance)
      w_context (8.0): context cost weight of diphone and monophone pieces, neighbours at distance 1 (>= 0; 0 off)
      w_context2 (2.0): context cost weight of the neighbours at distance 2 (>= 0; 0 off)
      smooth_hz (0.0): minimum-jerk smoothing cutoff in Hz (0 off)
      dp_lag (16): stream, dp: pieces left open before the oldest is forced (0 never)
      w_model (0.6): weight of the learned sliding-window model blended with unit selection (0..1; 0 off; needs the database's model file)
      model_gate (0.5): coverage gate: a phone served by a monophone or a viseme stand-in takes the model weight w_model + model_gate (1 - w_model), crossfaded over its boundaries (0..1; 0: w_model everywhere)
      join_mode (1): joins of spliced monophones: 0 as they are (a step), 1 offset spread over join_s, 2 pieces extended by their source's neighbouring frames and crossfaded over join_s
      join_s (0.06): half-width (s) of a monophone join's offset ramp or crossfade, each side at most half its phone (0..0.2)
    """
    __hash__: typing.ClassVar[None] = None
    def __copy__(self) -> GeneratorOptions:
        ...
    def __deepcopy__(self, memo: dict) -> GeneratorOptions:
        ...
    def __eq__(self, arg0: GeneratorOptions) -> bool:
        ...
    def __getstate__(self) -> dict:
        ...
    def __init__(self, **kwargs) -> None:
        """
        Options with the defaults, changed by the keywords given.
        """
    def __ne__(self, arg0: GeneratorOptions) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, arg0: dict) -> None:
        ...
    def replace(self, **kwargs) -> GeneratorOptions:
        """
        A copy with the keywords given changed.
        """
    def to_dict(self) -> dict:
        """
        {field: value}, in field order, the enums by name (for JSON).
        """
    def validate(self, rate: typing.SupportsFloat | typing.SupportsIndex | None = None) -> None:
        """
        Raises ValueError naming the first field out of range; with `rate` (the database's frame rate, Hz) smooth_hz must also lie below rate / 2.
        """
    @property
    def cap(self) -> int:
        """
        candidates kept per piece (>= 1)
        """
    @cap.setter
    def cap(self, arg1: typing.Any) -> None:
        ...
    @property
    def context_cost(self) -> ContextCost:
        """
        context cost table: viseme (class match) or graded (articulatory distance)
        """
    @context_cost.setter
    def context_cost(self, arg1: typing.Any) -> None:
        ...
    @property
    def dp_lag(self) -> int:
        """
        stream, dp: pieces left open before the oldest is forced (0 never)
        """
    @dp_lag.setter
    def dp_lag(self, arg1: typing.Any) -> None:
        ...
    @property
    def exact_tol(self) -> float:
        """
        tolerance (s) of an exact onset-duration match (>= 0)
        """
    @exact_tol.setter
    def exact_tol(self, arg1: typing.Any) -> None:
        ...
    @property
    def join_mode(self) -> int:
        """
        joins of spliced monophones: 0 as they are (a step), 1 offset spread over join_s, 2 pieces extended by their source's neighbouring frames and crossfaded over join_s
        """
    @join_mode.setter
    def join_mode(self, arg1: typing.Any) -> None:
        ...
    @property
    def join_s(self) -> float:
        """
        half-width (s) of a monophone join's offset ramp or crossfade, each side at most half its phone (0..0.2)
        """
    @join_s.setter
    def join_s(self, arg1: typing.Any) -> None:
        ...
    @property
    def k(self) -> int:
        """
        kbest: candidates averaged (>= 1)
        """
    @k.setter
    def k(self, arg1: typing.Any) -> None:
        ...
    @property
    def max_level(self) -> int:
        """
        longest unit looked up: 3 triphones, 2 diphones, 1 monophones
        """
    @max_level.setter
    def max_level(self, arg1: typing.Any) -> None:
        ...
    @property
    def model_gate(self) -> float:
        """
        coverage gate: a phone served by a monophone or a viseme stand-in takes the model weight w_model + model_gate (1 - w_model), crossfaded over its boundaries (0..1; 0: w_model everywhere)
        """
    @model_gate.setter
    def model_gate(self, arg1: typing.Any) -> None:
        ...
    @property
    def selection(self) -> Selection:
        """
        candidate selection: original (greedy), dp (Viterbi), kbest (average)
        """
    @selection.setter
    def selection(self, arg1: typing.Any) -> None:
        ...
    @property
    def smooth_hz(self) -> float:
        """
        minimum-jerk smoothing cutoff in Hz (0 off)
        """
    @smooth_hz.setter
    def smooth_hz(self, arg1: typing.Any) -> None:
        ...
    @property
    def tau(self) -> float:
        """
        target cost scale (s, > 0)
        """
    @tau.setter
    def tau(self, arg1: typing.Any) -> None:
        ...
    @property
    def w_cont(self) -> float:
        """
        original: continuity weight (>= 0)
        """
    @w_cont.setter
    def w_cont(self, arg1: typing.Any) -> None:
        ...
    @property
    def w_context(self) -> float:
        """
        context cost weight of diphone and monophone pieces, neighbours at distance 1 (>= 0; 0 off)
        """
    @w_context.setter
    def w_context(self, arg1: typing.Any) -> None:
        ...
    @property
    def w_context2(self) -> float:
        """
        context cost weight of the neighbours at distance 2 (>= 0; 0 off)
        """
    @w_context2.setter
    def w_context2(self, arg1: typing.Any) -> None:
        ...
    @property
    def w_join(self) -> float:
        """
        dp: join cost weight (>= 0)
        """
    @w_join.setter
    def w_join(self, arg1: typing.Any) -> None:
        ...
    @property
    def w_model(self) -> float:
        """
        weight of the learned sliding-window model blended with unit selection (0..1; 0 off; needs the database's model file)
        """
    @w_model.setter
    def w_model(self, arg1: typing.Any) -> None:
        ...
    @property
    def warp(self) -> Warp:
        """
        time warp: c0 piecewise linear, c1 monotone cubic
        """
    @warp.setter
    def warp(self, arg1: typing.Any) -> None:
        ...
class SegmentIndex:
    """
    Segment index of a motion database; keeps references to its arrays.
    """
    def __init__(self, phone_id: typing.Annotated[numpy.typing.ArrayLike, numpy.uint8], phone_start: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], phone_end: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], phone_offsets: typing.Annotated[numpy.typing.ArrayLike, numpy.int64], seg_level: typing.Annotated[numpy.typing.ArrayLike, numpy.uint8], seg_first: typing.Annotated[numpy.typing.ArrayLike, numpy.int32], seg_vector: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], pcs: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], offsets: typing.Annotated[numpy.typing.ArrayLike, numpy.int64], variance: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], rate: typing.SupportsFloat | typing.SupportsIndex, exclude: typing.Any = None) -> None:
        ...
    def generate(self, phones: typing.Annotated[numpy.typing.ArrayLike, numpy.uint8], bounds: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], substitute: typing.Annotated[numpy.typing.ArrayLike, numpy.uint8], options: GeneratorOptions, last_stage: typing.SupportsInt | typing.SupportsIndex = 3, viseme: typing.Annotated[numpy.typing.ArrayLike, numpy.uint8] | None = None, distance: typing.Annotated[numpy.typing.ArrayLike, numpy.float32] | None = None, restriction: typing.Annotated[numpy.typing.ArrayLike, numpy.uint8] | None = None) -> dict:
        """
        The whole generator in one call (GIL released) with GeneratorOptions `options`; last_stage 1 or 2 stops after the query or the selection. The context cost (w_context or w_context2 > 0) needs the table options.context_cost names: `viseme`, the (40,) viseme class table, or `distance`, the (40, 40) graded distances in 0..1. `restriction`, (N,) uint8 per-phone flags (1 no triphone centred on it, 2 no piece across the boundary after it, 4 / 8 keep only entries whose source left / right neighbour has another viseme class, which needs `viseme`; generator.h RestrictFlag), is for the coverage-matched evaluation.
        """
    def lookup(self, level: typing.SupportsInt | typing.SupportsIndex, ids: typing.Annotated[numpy.typing.ArrayLike, numpy.uint8]) -> numpy.typing.NDArray[numpy.int32]:
        ...
    def nearest(self, level: typing.SupportsInt | typing.SupportsIndex, ids: typing.Annotated[numpy.typing.ArrayLike, numpy.uint8], vector: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], tau: typing.SupportsFloat | typing.SupportsIndex, cap: typing.SupportsInt | typing.SupportsIndex) -> tuple:
        ...
    def present(self) -> numpy.typing.NDArray[numpy.bool]:
        ...
    def within(self, level: typing.SupportsInt | typing.SupportsIndex, ids: typing.Annotated[numpy.typing.ArrayLike, numpy.uint8], vector: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], tol: typing.SupportsFloat | typing.SupportsIndex) -> numpy.typing.NDArray[numpy.int32]:
        ...
    @property
    def n_indexed(self) -> int:
        ...
    @property
    def n_keys(self) -> int:
        ...
    @property
    def n_skipped(self) -> int:
        ...
class GeneratorStream:
    """
    The generator fed phone by phone; 300 Hz frames as soon as they are final.
    """
    def __init__(self, index: typing.Any, substitute: typing.Annotated[numpy.typing.ArrayLike, numpy.uint8], options: GeneratorOptions, viseme: typing.Annotated[numpy.typing.ArrayLike, numpy.uint8] | None = None, distance: typing.Annotated[numpy.typing.ArrayLike, numpy.float32] | None = None) -> None:
        ...
    def finish(self) -> None:
        ...
    def push(self, phone: typing.SupportsInt | typing.SupportsIndex, end: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    def push_first(self, phone: typing.SupportsInt | typing.SupportsIndex, start: typing.SupportsFloat | typing.SupportsIndex, end: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    def push_many(self, phones: typing.Annotated[numpy.typing.ArrayLike, numpy.uint8], ends: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> None:
        ...
    def take(self) -> numpy.typing.NDArray[numpy.float32]:
        """
        Newly final 300 Hz frames (n, K) float32.
        """
    @property
    def finished(self) -> bool:
        ...
    @property
    def forced(self) -> int:
        ...
    @property
    def frames_final(self) -> int:
        ...
    @property
    def frames_taken(self) -> int:
        ...
    @property
    def held(self) -> tuple[int, int, int]:
        ...
    @property
    def n_phones(self) -> int:
        ...
    @property
    def phone_levels(self) -> numpy.typing.NDArray[numpy.int8]:
        """
        (n,) int8 per phone pushed: the level code of its own unit (as the generator's phone_level), -1 until known (once the next phone is pushed and three are; the last at finish).
        """
    @property
    def pieces(self) -> int:
        ...
class SlidingWindowModel:
    """
    The sliding-window MLP's inference (cpp/sliding_window.h); copies its weights.
    """
    def __init__(self, n_offsets: typing.SupportsInt | typing.SupportsIndex, input_step: typing.SupportsFloat | typing.SupportsIndex, output_half: typing.SupportsInt | typing.SupportsIndex, frame_rate: typing.SupportsFloat | typing.SupportsIndex, phone_table: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], x_mean: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], x_scale: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], w1: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], b1: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], w2: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], b2: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], y_mean: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], y_scale: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    def blend(self, ids: typing.Annotated[numpy.typing.ArrayLike, numpy.uint8], bounds: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], rate: typing.SupportsFloat | typing.SupportsIndex, weight: typing.SupportsFloat | typing.SupportsIndex = 1.0, out: numpy.typing.NDArray[numpy.float32] | None = None, f0: typing.SupportsInt | typing.SupportsIndex = 0, f1: typing.SupportsInt | typing.SupportsIndex = -1, silence_ramp: typing.SupportsFloat | typing.SupportsIndex = 0.0, phone_weights: typing.Annotated[numpy.typing.ArrayLike, numpy.float64] | None = None, crossfade: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> numpy.typing.NDArray[numpy.float32]:
        """
        Frames f0..f1-1 (f1 -1: to the end) of the grid bounds[0] + f / rate: the model's PCs, or, with `out`, (1 - w) out + w model written into `out`, w = weight x the silence weight (silence_ramp > 0: 1 in speech, falling to 0 inside a silence over silence_ramp s; sliding_window.silence_weight_curve) x, with phone_weights (N,), their crossfade (sliding_window.phone_gate_curve).
        """
    def frames(self, ids: typing.Annotated[numpy.typing.ArrayLike, numpy.uint8], bounds: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.float32]:
        """
        (n, K) the averaged model frames bounds[0] + k / frame_rate.
        """
    @property
    def lookahead(self) -> float:
        ...
    @property
    def n_pcs(self) -> int:
        ...
def blend(bounds: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], rate: typing.SupportsFloat | typing.SupportsIndex, first: typing.Annotated[numpy.typing.ArrayLike, numpy.int32], len: typing.Annotated[numpy.typing.ArrayLike, numpy.int32], codes: typing.Annotated[numpy.typing.ArrayLike, numpy.uint8], trajs: list) -> numpy.typing.NDArray[numpy.float64]:
    ...
def bounded_weights(gram: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], rhs: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], upper: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], pairs: typing.Annotated[numpy.typing.ArrayLike, numpy.int32]) -> numpy.typing.NDArray[numpy.float64]:
    """
    Per frame: argmin w^T G w - 2 w^T r over 0 <= w <= upper, opposed pairs never both active.
    """
def fc_slopes(x: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], y: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.float64]:
    ...
def join_costs(a: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], b: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], scale: typing.SupportsFloat | typing.SupportsIndex) -> numpy.typing.NDArray[numpy.int64]:
    ...
def min_jerk(x: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], lam: typing.SupportsFloat | typing.SupportsIndex) -> numpy.typing.NDArray[numpy.float64]:
    ...
def min_jerk_lambda(cutoff_hz: typing.SupportsFloat | typing.SupportsIndex, rate: typing.SupportsFloat | typing.SupportsIndex) -> float:
    ...
def output_frames(bounds: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], rate: typing.SupportsFloat | typing.SupportsIndex) -> int:
    ...
def phone_names() -> list[str]:
    ...
def quantise_costs(costs: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.int64]:
    ...
def resampled_length(n: typing.SupportsInt | typing.SupportsIndex, rate_in: typing.SupportsFloat | typing.SupportsIndex, rate_out: typing.SupportsFloat | typing.SupportsIndex) -> int:
    ...
def spline_at_times(traj: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], rate_in: typing.SupportsFloat | typing.SupportsIndex, times: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.float32]:
    """
    Evaluate the quadratic B-spline through `traj` at the given times (s).
    """
def spline_resample(traj: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], rate_in: typing.SupportsFloat | typing.SupportsIndex, rate_out: typing.SupportsFloat | typing.SupportsIndex) -> numpy.typing.NDArray[numpy.float32]:
    """
    Quadratic B-spline resampling of a (frames[, channels]) float32 trajectory.
    """
def spline_resample_batch(y: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], src_offsets: typing.Annotated[numpy.typing.ArrayLike, numpy.int64], rate_in: typing.SupportsFloat | typing.SupportsIndex, rate_out: typing.SupportsFloat | typing.SupportsIndex, out: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], out_offsets: typing.Annotated[numpy.typing.ArrayLike, numpy.int64]) -> None:
    """
    Resample trajectories stored back to back into `out` (one call).
    """
def viterbi(unary: typing.Annotated[numpy.typing.ArrayLike, numpy.int64], counts: typing.Annotated[numpy.typing.ArrayLike, numpy.int32], pairwise: typing.Annotated[numpy.typing.ArrayLike, numpy.int64]) -> numpy.typing.NDArray[numpy.int32]:
    ...
def warp(kind: typing.SupportsInt | typing.SupportsIndex, x: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], y: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], t: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.float64]:
    """
    Time warp (0 C0, 1 C1) through knots x -> y at t.
    """
