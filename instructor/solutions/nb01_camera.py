"""Reference solutions of notebook 01 (the line feature, Eq. 5, and the depth from the width, Eq. 6)."""

import math

import numpy as np


def line_feature(eta1, eta2):
    x1, y1 = eta1
    x2, y2 = eta2
    theta = math.pi / 2 + math.atan((x2 - x1) / (y2 - y1))
    r = x1 * math.sin(theta) + y1 * math.cos(theta)
    return np.array([theta, r])


def depth(rho, D, fu):
    return fu * D / rho


SOLUTIONS = {"line-feature": line_feature, "depth-from-width": depth}
