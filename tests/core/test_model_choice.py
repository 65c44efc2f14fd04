"""Automatic model choice: the cheapest model that meets the tolerance, checked independently."""
import numpy as np
import pytest

from basis_lighting.addon.core.basis import projection
from basis_lighting.addon.core.model import choose, fit


@pytest.mark.parametrize("name", ["forest", "studio", "sunrise"])
def test_sh_choice_is_the_smallest_that_meets(hdris, name):
    from tests.data import read_exr
    img = read_exr(hdris[name])
    choice = choose.choose(img, method="SH", tolerance=0.01)
    assert choice.met and choice.chosen.method == "SH"
    bands = choice.chosen.size
    assert bands in (1, 2, 3) or bands % 2 == 1  # 4, 6, 8 ... add only A_l = 0 bands
    # Independently: a separate projection at exactly that size meets 1 %, the next smaller
    # allowed size does not (auto window included, as the choice may use it).
    allowed = [b for b in choose.SH_BANDS if b <= bands]
    meets = lambda b: any(
        e["rel_rms"] <= 0.01 and e["min_rel"] >= -1e-4
        for e in (fit.project_sh(img, bands=b, window_kind=w).errors for w in ("NONE", "AUTO")))
    assert meets(bands)
    if len(allowed) > 1:
        assert not meets(allowed[-2])


def test_auto_picks_the_cheapest_across_methods(hdris):
    from tests.data import read_exr
    img = read_exr(hdris["sunrise"])
    choice = choose.choose(img, method="AUTO", tolerance=0.01)
    passing = [c for c in choice.candidates if c.meets]
    assert {c.method for c in choice.candidates} == {"SH", "HAAR"}
    assert choice.chosen.cost == min(c.cost for c in passing)
    assert choice.chosen.errors["rel_rms"] <= 0.01 and choice.chosen.errors["min_rel"] >= -1e-4


def test_one_projection_serves_every_sh_candidate(forest, monkeypatch):
    calls = []
    real = projection.project
    monkeypatch.setattr(projection, "project", lambda *a, **k: calls.append(a[2]) or real(*a, **k))
    choose.choose(forest, method="SH", tolerance=0.01)
    assert calls == [17]


def test_nothing_meets_reports_the_most_accurate(forest):
    choice = choose.choose(forest, method="SH", tolerance=1e-6)
    assert not choice.met
    assert choice.chosen.errors["rel_rms"] == min(c.errors["rel_rms"] for c in choice.candidates)


def test_sun_needs_no_negative_irradiance():
    from tests.samples import sun_world
    choice = choose.choose(sun_world() + np.float32(1e-3), method="SH", tolerance=0.5)
    assert choice.chosen.errors["min_rel"] >= -1e-4  # chosen with the auto window if it rings
