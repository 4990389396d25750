// The generator's options: one struct, one set of defaults, used by the one-call generator
// (GeneratorJob), the stream (GeneratorStream) and, bound once as
// thinkhead_native.GeneratorOptions, by Python, the numpy reference, the evaluation, the
// command line and the benchmarks.
//
// The defaults are the ones the held-out evaluation chose (docs/evaluation.md: 896 GRID s1
// sentences, 10 folds): kbest averaging beats dp and the original's greedy selection by about
// 0.05 in PC1 R; k = 20 is the plateau; an exact tolerance of 0 (the original's is 10 ms)
// because the exact level starves kbest of candidates; the context cost lifts the fallback
// levels, graded (articulatory distances, 8 at distance 1, 2 at distance 2) more than the
// viseme classes (4, distance 1 only: the default before; docs/evaluation.md, "A graded
// context cost"); c0/c1, tau, cap and the weights change R by <= 0.003; smoothing (off) adds
// <= 0.001 and a stream cannot do it; the joins of spliced monophones (offset, 60 ms) lift unit
// selection where they occur (coverage-matched digits 0.604 -> 0.654) and never lower the blend.
//
// To add an option: a field below (its default and a comment), its check in Validate(), and
// its line in VisitFields(). ToString(), ==, and the Python binding (keyword constructor,
// properties, repr, pickling, replace) all go through VisitFields; nothing else changes.
#pragma once
#include <string>

#include "warp_blend.h"  // Warp

namespace thinkhead {

// How a piece's candidate is chosen (generator.h, step 3).
enum class Selection : int { kOriginal = 0, kDp = 1, kKBest = 2 };
// What the context cost compares (generator.h, step 2): the viseme classes of the neighbours
// (same class 0, another 1), or their graded articulatory distance (the caller's table).
enum class ContextCost : int { kViseme = 0, kGraded = 1 };

struct GeneratorOptions {
  Selection selection = Selection::kKBest;  // original (greedy), dp (Viterbi) or kbest (average)
  Warp warp = Warp::kC1;                    // c0 piecewise linear, c1 monotone cubic
  int k = 20;                               // kbest: candidates averaged
  int cap = 40;                             // candidates kept per piece
  double exact_tol = 0.0;                   // s, every vector component of an "exact" match
  double tau = 0.020;                       // s, target cost scale
  double w_cont = 1.0;                      // original: continuity weight
  double w_join = 1.0;                      // dp: join cost weight
  int max_level = 3;                        // longest span looked up: 3 triphones, 2 diphones, 1 monophones
  // Context cost of diphone and monophone pieces (generator.h): per outer neighbour, w_context
  // (distance 1) or w_context2 (distance 2) times the table's value for the target's and the
  // entry's source neighbour; the table: viseme classes differ (0/1) or the graded
  // articulatory distance (context_cost). Both weights 0 = off.
  ContextCost context_cost = ContextCost::kGraded;
  double w_context = 8.0;
  double w_context2 = 2.0;
  double smooth_hz = 0.0;  // minimum-jerk cutoff (Hz); 0 = off (the stream refuses smoothing)
  // Stream, dp only: pieces left open before the oldest is forced (stream.h); 0 = never force.
  int dp_lag = 16;
  // Weight of the sliding-window model (cpp/sliding_window.h) in the output: (1 - w) unit
  // selection + w model, every frame; used where the database has a model file (the
  // generator's `model`), ignored without one; 0 = unit selection alone.
  double w_model = 0.6;
  // The coverage gate of the model's weight: a phone the database serves by a monophone or a
  // viseme stand-in (no triphone or diphone holds it with a neighbour) takes the weight
  // w_model + model_gate (1 - w_model) instead, crossfaded over its boundaries
  // (sliding_window.py, gate_phone_weights); 0 = w_model everywhere (the constant weight).
  double model_gate = 0.5;
  // Joins of spliced monophones (a split diphone's two monophone pieces: nothing overlaps
  // there, so the blend has a step; generator.md, "Joins"): join_mode 0 leaves them (the step),
  // 1 spreads the step as an offset (raised cosine) over join_s into both sides (the default:
  // docs/evaluation.md, "Continuous joins"), 2 extends each piece by its source recording's
  // neighbouring frames (time-warped with it) and crossfades the two over join_s each side of
  // the boundary. Each side at most half its phone. Every other frame is unchanged, bit for bit.
  int join_mode = 1;
  double join_s = 0.06;

  // Throws std::invalid_argument naming the first field out of range and its allowed range:
  //   selection original|dp|kbest; warp c0|c1; k >= 1; cap >= 1; exact_tol finite >= 0;
  //   tau finite > 0; w_cont, w_join, w_context, w_context2 finite >= 0; max_level 1..3;
  //   context_cost viseme|graded;
  //   smooth_hz 0 or finite > 0, and below rate / 2 when `rate` (> 0, the database's frame
  //   rate) is given; dp_lag >= 0; w_model and model_gate finite in 0..1; join_mode 0..2;
  //   join_s finite in 0..0.2.
  void Validate(double rate = 0.0) const;
  // GeneratorOptions(selection="kbest", warp="c1", k=20, ...): every field, in VisitFields
  // order, numbers exact (shortest round-trip), so that the Python repr evaluates back.
  std::string ToString() const;

  // Every field once: v(name, member pointer, doc) in declaration order.
  template <class Visitor>
  static void VisitFields(Visitor&& v) {
    v("selection", &GeneratorOptions::selection,
      "candidate selection: original (greedy), dp (Viterbi), kbest (average)");
    v("warp", &GeneratorOptions::warp, "time warp: c0 piecewise linear, c1 monotone cubic");
    v("k", &GeneratorOptions::k, "kbest: candidates averaged (>= 1)");
    v("cap", &GeneratorOptions::cap, "candidates kept per piece (>= 1)");
    v("exact_tol", &GeneratorOptions::exact_tol, "tolerance (s) of an exact onset-duration match (>= 0)");
    v("tau", &GeneratorOptions::tau, "target cost scale (s, > 0)");
    v("w_cont", &GeneratorOptions::w_cont, "original: continuity weight (>= 0)");
    v("w_join", &GeneratorOptions::w_join, "dp: join cost weight (>= 0)");
    v("max_level", &GeneratorOptions::max_level, "longest unit looked up: 3 triphones, 2 diphones, 1 monophones");
    v("context_cost", &GeneratorOptions::context_cost,
      "context cost table: viseme (class match) or graded (articulatory distance)");
    v("w_context", &GeneratorOptions::w_context,
      "context cost weight of diphone and monophone pieces, neighbours at distance 1 (>= 0; 0 off)");
    v("w_context2", &GeneratorOptions::w_context2, "context cost weight of the neighbours at distance 2 (>= 0; 0 off)");
    v("smooth_hz", &GeneratorOptions::smooth_hz, "minimum-jerk smoothing cutoff in Hz (0 off)");
    v("dp_lag", &GeneratorOptions::dp_lag, "stream, dp: pieces left open before the oldest is forced (0 never)");
    v("w_model", &GeneratorOptions::w_model,
      "weight of the learned sliding-window model blended with unit selection (0..1; 0 off; needs the database's "
      "model file)");
    v("model_gate", &GeneratorOptions::model_gate,
      "coverage gate: a phone served by a monophone or a viseme stand-in takes the model weight w_model + "
      "model_gate (1 - w_model), crossfaded over its boundaries (0..1; 0: w_model everywhere)");
    v("join_mode", &GeneratorOptions::join_mode,
      "joins of spliced monophones: 0 as they are (a step), 1 offset spread over join_s, 2 pieces extended by their "
      "source's neighbouring frames and crossfaded over join_s");
    v("join_s", &GeneratorOptions::join_s,
      "half-width (s) of a monophone join's offset ramp or crossfade, each side at most half its phone (0..0.2)");
  }
};

bool operator==(const GeneratorOptions& a, const GeneratorOptions& b);
inline bool operator!=(const GeneratorOptions& a, const GeneratorOptions& b) { return !(a == b); }

// Lowercase names: original, dp, kbest; c0, c1; viseme, graded. Parse returns false for an
// unknown name.
const char* ToString(Selection s);
const char* ToString(Warp w);
const char* ToString(ContextCost c);
bool Parse(const std::string& name, Selection* out);
bool Parse(const std::string& name, Warp* out);
bool Parse(const std::string& name, ContextCost* out);

}  // namespace thinkhead
