"""The lead-in check (Margins.legs_keep_margin): legs from where the vehicle is to a new path keep the
safety margin from known obstacles, or at least never go deeper into it than where they start."""

from __future__ import annotations

import numpy as np
import pytest

from uavnav.geo import GeoOrigin
from uavnav.runner.margins import Margins
from uavnav.world.grid import GridSpec
from uavnav.world.sensing import KnownMap

CELL_M = 2.0


@pytest.fixture
def margins() -> Margins:
    grid = GridSpec((20, 20, 10), CELL_M, GeoOrigin(47.0, 8.0, 400.0))
    prior = grid.empty()
    prior[10, 10, 5] = True              # a cube of 2 m centred at (20, 20, 10) m: faces at 19 and 21
    return Margins(KnownMap(grid, prior), grid, safety_margin_m=1.5, tracking_allowance_m=0.5)


def test_a_leg_well_clear_of_the_obstacle_keeps_the_margin(margins: Margins) -> None:
    assert margins.legs_keep_margin(np.array([[5.0, 25.0, 10.0], [35.0, 25.0, 10.0]]))   # 4 m past it


def test_a_leg_grazing_the_obstacle_is_refused(margins: Margins) -> None:
    # 0.5 m past the face at y = 21: inside the 1.5 m margin
    assert not margins.legs_keep_margin(np.array([[5.0, 21.5, 10.0], [35.0, 21.5, 10.0]]))


def test_only_the_bad_leg_of_several_fails_the_polyline(margins: Margins) -> None:
    ok = [[5.0, 30.0, 10.0], [35.0, 30.0, 10.0]]
    assert margins.legs_keep_margin(np.array(ok))
    assert not margins.legs_keep_margin(np.array([*ok, [20.0, 20.5, 10.0]]))   # ends inside the cube


def test_a_leg_leaving_the_margin_is_allowed_and_one_going_deeper_is_not(margins: Margins) -> None:
    inside = [20.0, 21.8, 10.0]                  # 0.8 m from the face
    assert margins.legs_keep_margin(np.array([inside, [20.0, 30.0, 10.0]]))      # straight away
    assert not margins.legs_keep_margin(np.array([inside, [20.0, 21.2, 10.0]]))  # nearer still
