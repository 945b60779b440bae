"""Stages 4-6, plan: the reference path, point-to-point comparisons, the quintic B-spline, the
rehabilitation evaluation factors and the constrained optimum (``waistmodel plan``)."""
