#include "generator_options.h"

#include <charconv>
#include <cmath>
#include <stdexcept>
#include <string>
#include <type_traits>

namespace thinkhead {

namespace {

// The shortest text that reads back as the same double, Python style (1.0, 0.02, 1e-05).
std::string number(double v) {
  if (std::isnan(v)) return "float(\"nan\")";
  if (std::isinf(v)) return v > 0 ? "float(\"inf\")" : "float(\"-inf\")";
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  std::string s(buf, r.ptr);
  if (s.find_first_of(".e") == std::string::npos) s += ".0";
  return s;
}

// An enum by its name, or, out of range (only a cast makes one), as the Python enum of its value.
template <class E>
std::string enum_text(E v, const char* type) {
  const std::string name = ToString(v);
  if (name != "?") return "\"" + name + "\"";
  return std::string(type) + "(" + std::to_string(static_cast<int>(v)) + ")";
}
std::string text(Selection v) { return enum_text(v, "Selection"); }
std::string text(Warp v) { return enum_text(v, "Warp"); }
std::string text(ContextCost v) { return enum_text(v, "ContextCost"); }
std::string text(int v) { return std::to_string(v); }
std::string text(double v) { return number(v); }

[[noreturn]] void bad(const char* field, const std::string& allowed, const std::string& got) {
  throw std::invalid_argument(std::string("GeneratorOptions.") + field + " must be " + allowed + ", got " + got);
}

void at_least(const char* field, int v, int lo) {
  if (v < lo) bad(field, ">= " + std::to_string(lo), std::to_string(v));
}

void non_negative(const char* field, double v) {
  if (!(v >= 0.0) || !std::isfinite(v)) bad(field, "finite and >= 0", number(v));
}

}  // namespace

const char* ToString(Selection s) {
  switch (s) {
    case Selection::kOriginal:
      return "original";
    case Selection::kDp:
      return "dp";
    case Selection::kKBest:
      return "kbest";
  }
  return "?";
}

const char* ToString(Warp w) {
  switch (w) {
    case Warp::kC0:
      return "c0";
    case Warp::kC1:
      return "c1";
  }
  return "?";
}

const char* ToString(ContextCost c) {
  switch (c) {
    case ContextCost::kViseme:
      return "viseme";
    case ContextCost::kGraded:
      return "graded";
  }
  return "?";
}

bool Parse(const std::string& name, Selection* out) {
  for (Selection s : {Selection::kOriginal, Selection::kDp, Selection::kKBest}) {
    if (name == ToString(s)) {
      *out = s;
      return true;
    }
  }
  return false;
}

bool Parse(const std::string& name, Warp* out) {
  for (Warp w : {Warp::kC0, Warp::kC1}) {
    if (name == ToString(w)) {
      *out = w;
      return true;
    }
  }
  return false;
}

bool Parse(const std::string& name, ContextCost* out) {
  for (ContextCost c : {ContextCost::kViseme, ContextCost::kGraded}) {
    if (name == ToString(c)) {
      *out = c;
      return true;
    }
  }
  return false;
}

void GeneratorOptions::Validate(double rate) const {
  if (selection != Selection::kOriginal && selection != Selection::kDp && selection != Selection::kKBest) {
    bad("selection", "original, dp or kbest", std::to_string(static_cast<int>(selection)));
  }
  if (warp != Warp::kC0 && warp != Warp::kC1) bad("warp", "c0 or c1", std::to_string(static_cast<int>(warp)));
  at_least("k", k, 1);
  at_least("cap", cap, 1);
  non_negative("exact_tol", exact_tol);
  if (!(tau > 0.0) || !std::isfinite(tau)) bad("tau", "finite and > 0 (seconds)", number(tau));
  non_negative("w_cont", w_cont);
  non_negative("w_join", w_join);
  if (max_level < 1 || max_level > 3) {
    bad("max_level", "1 (monophones), 2 (diphones) or 3 (triphones)", std::to_string(max_level));
  }
  if (context_cost != ContextCost::kViseme && context_cost != ContextCost::kGraded) {
    bad("context_cost", "viseme or graded", std::to_string(static_cast<int>(context_cost)));
  }
  non_negative("w_context", w_context);
  non_negative("w_context2", w_context2);
  if (rate > 0.0) {
    if (!(smooth_hz >= 0.0 && smooth_hz < rate / 2.0)) {
      bad("smooth_hz", "0 (off) or a cutoff in Hz below " + number(rate / 2.0) + " (half the rate)", number(smooth_hz));
    }
  } else {
    non_negative("smooth_hz", smooth_hz);
  }
  at_least("dp_lag", dp_lag, 0);
  if (!(w_model >= 0.0 && w_model <= 1.0)) bad("w_model", "within 0..1", number(w_model));
  if (join_mode < 0 || join_mode > 2) {
    bad("join_mode", "0 (off), 1 (offset) or 2 (extend and crossfade)", std::to_string(join_mode));
  }
  if (!(join_s >= 0.0 && join_s <= 0.2)) bad("join_s", "within 0..0.2 (seconds)", number(join_s));
  if (!(model_gate >= 0.0 && model_gate <= 1.0)) bad("model_gate", "within 0..1", number(model_gate));
}

std::string GeneratorOptions::ToString() const {
  std::string s = "GeneratorOptions(";
  bool first = true;
  VisitFields([&](const char* name, auto member, const char*) {
    s += first ? "" : ", ";
    s += name;
    s += "=";
    s += text(this->*member);
    first = false;
  });
  return s + ")";
}

bool operator==(const GeneratorOptions& a, const GeneratorOptions& b) {
  bool same = true;
  // Doubles compare as numbers (0.0 == -0.0; a NaN equals nothing, as in Python).
  GeneratorOptions::VisitFields([&](const char*, auto member, const char*) { same = same && a.*member == b.*member; });
  return same;
}

}  // namespace thinkhead
