"""The [numerics] schema is declared once (wavegym.numerics): the scene reader, the planner and
SPHConfig take their keys, bounds, defaults and error wording from it."""
from __future__ import annotations

import dataclasses

import pytest

from wavegym import numerics
from wavegym.errors import SceneError
from wavegym.plan import plan
from wavegym.scene import Numerics, parse_scene
from wavegym.sph.config import SPHConfig

SCENE = """
[tank]
length = 2.0
depth = 0.1
[piston]
stroke_limit = 0.1
velocity_limit = 0.5
acceleration_limit = 4.0
[[probes]]
name = "eta"
kind = "elevation"
x = 0.5
[waves]
type = "regular"
period = 1.0
amplitude = 0.005
"""


def _scene_error(numerics_toml: str) -> str:
    with pytest.raises(SceneError) as e:
        parse_scene(SCENE + "[numerics]\n" + numerics_toml, source="x.toml")
    return str(e.value)


def _config_error(**kw) -> str:
    with pytest.raises(ValueError) as e:
        SPHConfig(**{"length": 2.0, "depth": 0.1, "dp": 0.01, **kw})
    return str(e.value)


def test_the_scene_and_the_solver_take_their_keys_and_defaults_from_the_schema():
    assert tuple(f.name for f in dataclasses.fields(Numerics)) == numerics.KEYS
    config_defaults = {f.name: f.default for f in dataclasses.fields(SPHConfig)}
    for f in numerics.FIELDS:
        if f.default is not None:
            assert config_defaults[f.name] == f.default, f.name
    # what the planner does not set itself goes to SPHConfig as the scene's preset and keys give it
    scene = parse_scene(SCENE + "[numerics]\ndp = 0.01\ncoefh = 2.0\ndamping_length = 0.5\ndiffusion = \"molteni\"\n")
    overrides = scene.numerics.sph_overrides()
    assert "dp" not in overrides and "damping_length" not in overrides
    expected = {f.name: numerics.preset_value(numerics.DEFAULT_PRESET, f.name) for f in numerics.FIELDS
                if not f.planned}
    assert overrides == {**expected, "coefh": 2.0, "diffusion": "molteni"}


@pytest.mark.parametrize("field", [f for f in numerics.FIELDS if f.bounds and f.name != "dp"], ids=lambda f: f.name)
def test_every_bound_is_enforced_alike_by_the_scene_and_sph_config(field):
    """Just past each bound both refuse with the same words; on an inclusive bound both accept."""
    for word, bound in field.bounds.items():
        outside = bound - 1e-3 if word in ("gt", "ge") else bound + 1e-3
        problem = field.problem(outside)
        assert problem is not None and problem.startswith("must be")
        assert f"x.toml: [numerics].{field.name} {problem}" in _scene_error(f"{field.name} = {outside!r}")
        assert _config_error(**{field.name: outside}) == f"SPHConfig.{field.name}: {problem}"
        if word in ("ge", "le"):
            parse_scene(SCENE + f"[numerics]\n{field.name} = {float(bound)!r}\n")
            SPHConfig(length=2.0, depth=0.1, dp=0.01, **{field.name: float(bound)})


def test_the_choices_are_the_schemas():
    for field in (numerics.BY_NAME["diffusion"],):
        msg = _scene_error(f'{field.name} = "fancy"')
        assert f"[numerics].{field.name} must be one of {', '.join(map(repr, field.choices))}, got 'fancy'" in msg
        assert "must be one of" in _config_error(**{field.name: "fancy"})
        for choice in field.choices:
            SPHConfig(length=2.0, depth=0.1, dp=0.01, **{field.name: choice})


def test_ten_particles_over_the_depth_is_one_rule():
    """dp <= depth/10 at depth 0.1 m: 10 mm passes everywhere, 10.5 mm fails in the scene, the planner
    (an explicit --dp) and SPHConfig."""
    assert numerics.max_dp(0.1) == pytest.approx(0.01)
    parse_scene(SCENE + "[numerics]\ndp = 0.01\n")
    SPHConfig(length=2.0, depth=0.1, dp=0.01)
    assert "[numerics].dp must be at most depth/10 = 0.01 m" in _scene_error("dp = 0.0105")
    with pytest.raises(SceneError, match="coarser than depth/10 = 0.01 m"):
        plan(parse_scene(SCENE), dp=0.0105)
    assert "SPHConfig.dp: must be at most depth/10 = 0.01 m" in _config_error(dp=0.0105)


@pytest.mark.parametrize("line, key", [('gradient_correction = "surface"', "gradient_correction"),
                                       ('scheme = "verlet"', "scheme"), ('boundary = "mdbc"', "boundary"),
                                       ('boundary_slip = "free-slip"', "boundary_slip"),
                                       ('shifting = "fickian"', "shifting")])
def test_a_scene_asking_for_a_removed_option_is_refused_in_one_line(tmp_path, line, key):
    """The kernel gradient correction (docs/notes/kernel-gradient-correction.md), the Verlet scheme, mDBC
    and Fickian shifting (docs/notes/boundary-and-shifting.md) were taken out: a scene that still names one
    is refused before any tank is built, naming the file and the key."""
    from pathlib import Path

    from wavegym.scene import load_scene

    tiny = (Path(__file__).resolve().parent.parent / "configs" / "tiny.toml").read_text()
    assert tiny.rstrip().splitlines()[-1].startswith(("[numerics]", "settle", "coef", "dp", "lattice", "preset"))
    path = tmp_path / "old.toml"
    path.write_text(tiny.rstrip() + f"\n{line}\n")
    with pytest.raises(SceneError) as e:
        load_scene(str(path))
    msg = str(e.value)
    assert "\n" not in msg and "old.toml" in msg and key in msg, msg
