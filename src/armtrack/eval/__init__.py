"""Scoring tracks against ground truth (figures in :mod:`armtrack.eval.metrics`)."""

from armtrack.eval.metrics import EvalOptions, Evaluation, MarkRepeatability, align, evaluate, score

__all__ = ["EvalOptions", "Evaluation", "MarkRepeatability", "align", "evaluate", "score"]
