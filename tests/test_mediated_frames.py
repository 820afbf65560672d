"""The Frame vocabulary and the six frames of the paper."""

import math
import pickle

import pytest
from hypothesis import given
from hypothesis import strategies as st

from domains.mediated import FRAMES, POINTS, Frame, salient_points

coordinate = st.floats(-3.0, 3.0, allow_nan=False)
point = st.tuples(coordinate, coordinate)


def _points(pick, disc=(1.0, 0.5), tip=(-0.5, 1.0), corner=(-1.0, 0.0), end=(0.3, -1.2)):
    return salient_points(disc, tip, corner, end, (-0.4, 0.0), pick)


def _unit(v):
    n = math.hypot(*v)
    return (v[0] / n, v[1] / n)


@given(point, point, point, point, st.integers(1, 4))
def test_directions_are_unit_and_never_parallel(disc, tip, corner, end, pick):
    points = salient_points(disc, tip, corner, end, (0.1, 0.2), pick)
    for frame in FRAMES.values():
        e1x, e1y, e2x, e2y = frame.directions(points, 0.7)
        assert math.hypot(e1x, e1y) == pytest.approx(1.0)
        assert math.hypot(e2x, e2y) == pytest.approx(1.0)
        assert abs(e1x * e2y - e1y * e2x) >= 1e-6


def test_the_six_frames_match_their_definitions():
    O, D, H, K, E, C = (0, 0), (1.0, 0.5), (-0.5, 1.0), (-1.0, 0.0), (0.3, -1.2), (-0.4, 0.0)

    def sub(a, b):
        return (a[0] - b[0], a[1] - b[1])

    def rot(v):
        return (-v[1], v[0])

    for pick, P, Q in ((2, H, E), (3, K, H), (4, E, K)):
        pts = _points(pick)
        expected = {
            "world": ((1, 0), (0, 1)),
            "centroid_fixpoint": (_unit(sub(P, C)), rot(_unit(sub(P, C)))),
            "fixpoint_fixpoint": (_unit(sub(Q, P)), rot(_unit(sub(Q, P)))),
            "disc_hook_goal": (_unit(sub(H, D)), _unit(sub(O, D))),
            "disc_hook_fixpoint": (_unit(sub(H, D)), _unit(sub(P, D)) if P != H else None),
            "goal_hook_fixpoint": (_unit(sub(H, O)), _unit(sub(P, O)) if P != H else None),
        }
        for name, (e1, e2) in expected.items():
            got = FRAMES[name].directions(pts)
            assert got[:2] == pytest.approx(e1), (name, pick)
            if e2 is None:
                e2 = rot(e1)
            assert got[2:] == pytest.approx(e2), (name, pick)


def test_degenerate_frames_fall_back():
    pts = _points(1)  # the disc: P = C = Q = D
    angle = 0.3
    for name in ("centroid_fixpoint", "fixpoint_fixpoint"):
        got = FRAMES[name].directions(pts, angle)
        c, s = math.cos(angle), math.sin(angle)
        assert got == pytest.approx((c, s, -s, c))
    e1 = _unit((-0.5 - 1.0, 1.0 - 0.5))
    assert FRAMES["disc_hook_fixpoint"].directions(pts) == pytest.approx((*e1, -e1[1], e1[0]))
    pts = _points(2)  # goal_hook_fixpoint at the tip: e2 parallel to e1
    e1 = _unit((-0.5, 1.0))
    assert FRAMES["goal_hook_fixpoint"].directions(pts) == pytest.approx((*e1, -e1[1], e1[0]))


def test_frame_vocabulary():
    assert Frame("disc", "hook_tip", "goal") == FRAMES["disc_hook_goal"]
    assert Frame("origin", "unit_x", "unit_y") == FRAMES["world"]
    assert repr(Frame("disc", "hook_tip", "goal")) == "Frame('disc', 'hook_tip', 'goal')"
    assert Frame("corner", "disc").name == "corner-disc"
    frame = Frame("goal", "next_fixpoint", "disc", name="mine")
    assert pickle.loads(pickle.dumps(frame)) == frame and len({frame, frame}) == 1
    assert set(POINTS) >= {"goal", "disc", "hook_tip", "corner", "hook_end", "centroid"}
    with pytest.raises(ValueError, match="'x' parameter of Frame"):
        Frame("disc", "moon")
    with pytest.raises(ValueError, match="must differ"):
        Frame("disc", "disc")
    with pytest.raises(TypeError, match="'origin'"):
        Frame(3, "disc")
