"""Bad input gets a ValueError naming the argument."""

import numpy as np
import pytest

from mobman import EndogenousKinematics, FourierBasis, paper, plan
from mobman.model import car_with_rtr_arm, kinematic_car, rtr_arm

P0 = paper.initial_configuration()


@pytest.fixture(scope="module")
def kin():
    return paper.kinematics("P")


@pytest.mark.parametrize("call, match", [
    (lambda k: k.output(np.zeros(12)), r"p must have shape \(13,\)"),
    (lambda k: k.jacobian(np.zeros((13, 1))), r"p must have shape"),
    (lambda k: k.jacobian(np.full(13, np.nan)), r"p must be finite"),
    (lambda k: k.dexterity("abc"), r"p must be an array of numbers"),
    (lambda k: k.pinv([np.inf] + [0.0] * 12), r"p must be finite"),
    (lambda k: plan(k, P0, [0, 0]), r"yd must have shape \(3,\)"),
    (lambda k: plan(k, P0[:5], paper.YD), r"p0 must have shape"),
    (lambda k: plan(k, P0, paper.YD, algorithm="newton"),
     r"unknown algorithm 'newton'; expected one of 'pinv', 'extended', 'adjoint'"),
    (lambda k: plan(k, P0, paper.YD, method="rk4"), r"unknown method 'rk4'"),
    (lambda k: plan(k, P0, paper.YD, gamma=0), r"gamma must be > 0"),
    (lambda k: plan(k, P0, paper.YD, tol=-1), r"tol must be > 0"),
    (lambda k: plan(k, P0, paper.YD, algorithm="adjoint",
                    nullspace="dexterity"), r"nullspace applies"),
    (lambda k: plan(k, P0, paper.YD, nullspace="more"), r"nullspace must be"),
    (lambda k: plan("kin", P0, paper.YD), r"kin must be an EndogenousKinematics"),
])
def test_bad_arguments(kin, call, match):
    with pytest.raises(ValueError, match=match):
        call(kin)


@pytest.mark.parametrize("call, match", [
    (lambda: EndogenousKinematics(car_with_rtr_arm(), [0, 0, 0]),
     r"q0 must have shape \(4,\)"),
    (lambda: EndogenousKinematics(car_with_rtr_arm(), [0, 0, 0, 0], T=0),
     r"T must be > 0"),
    (lambda: EndogenousKinematics(car_with_rtr_arm(), [0, 0, 0, 0], T=-1.0),
     r"T must be > 0"),
    (lambda: EndogenousKinematics(car_with_rtr_arm(), [0, 0, 0, 0], steps=2.5),
     r"steps must be an integer"),
    (lambda: EndogenousKinematics("car", [0, 0, 0, 0]), r"robot must be"),
    (lambda: FourierBasis(1.0, harmonics=-1), r"harmonics must be >= 0"),
    (lambda: rtr_arm(l2=-0.6), r"l2 must be >= 0"),
    (lambda: rtr_arm(l3=-0.1), r"l3 must be >= 0"),
    (lambda: kinematic_car(length=0), r"length must be > 0"),
    (lambda: paper.kinematics("S"), r"unknown start 'S'; expected one of 'P', 'Q', 'R'"),
    (lambda: paper.run("P", "gradient"), r"unknown algorithm 'gradient'"),
    (lambda: paper.kinematics("P", q04=np.nan), r"q0 must be finite"),
])
def test_bad_set_up(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_missing_extension():
    from mobman.model import MobileManipulator
    robot = MobileManipulator(kinematic_car(), rtr_arm())
    kin = EndogenousKinematics(robot, [0, 0, 0, 0])
    with pytest.raises(ValueError, match="no output extension"):
        kin.extended_jacobian(P0)
    res_kw = dict(algorithm="extended")
    with pytest.raises(ValueError, match="no output extension"):
        plan(kin, P0, paper.YD, **res_kw)
