import numpy as np
import pytest

from raps.primitives import PRIMITIVE_NAMES, ActionCodec, build_specs
from raps.suites.metaworld import DEFAULTS as MW


def all_specs(dummy="3dof"):
    return build_specs(PRIMITIVE_NAMES, MW.low_level_steps, MW.move_range, dummy)


def test_metaworld_layout_is_10_plus_15():
    codec = ActionCodec(build_specs(MW.primitive_set, MW.low_level_steps, MW.move_range))
    assert (codec.num_primitives, codec.size) == (10, 25)
    # Arg slices tile [K, K + A) in primitive order with no gaps.
    starts = [s.start for s in codec.arg_slices]
    assert starts[0] == 10 and all(a.stop == b.start for a, b in zip(codec.arg_slices, codec.arg_slices[1:]))


@pytest.mark.parametrize("dummy,extra", [("3dof", 0), ("6dof", 3)])
def test_dummy_switch_changes_arg_count(dummy, extra):
    codec = ActionCodec(build_specs(MW.primitive_set, MW.low_level_steps, MW.move_range, dummy))
    assert codec.size == 25 + extra


def test_no_dummy_drops_move_delta():
    specs = build_specs(MW.primitive_set, MW.low_level_steps, MW.move_range, None)
    assert "move_delta_ee_pose" not in [s.name for s in specs] and len(specs) == 9


@pytest.mark.parametrize("dummy", ["3dof", "6dof"])
def test_round_trip_every_primitive(dummy):
    codec = ActionCodec(all_specs(dummy))
    rng = np.random.default_rng(0)
    for spec in codec.specs:
        for _ in range(5):
            args = rng.uniform(spec.low, spec.high)
            action = codec.encode(spec.name, *args)
            assert codec.space.contains(action)
            name, decoded = codec.decode(action)
            assert name == spec.name
            np.testing.assert_allclose(decoded, args, atol=1e-5 * (spec.high - spec.low).max())


def test_encode_rejects_out_of_range_and_unknown():
    codec = ActionCodec(all_specs())
    with pytest.raises(ValueError, match=r"lift: arg z=.* outside \[0, 0.3\]"):
        codec.encode("lift", 0.5)
    with pytest.raises(ValueError, match="lift"):
        codec.encode("lift", -0.01)
    with pytest.raises(ValueError, match="takes 3 args"):
        codec.encode("move_delta_ee_pose", 0.1)
    with pytest.raises(ValueError, match="unknown primitive 'jump'.*grasp"):
        codec.encode("jump", 0.1)
    with pytest.raises(ValueError):
        codec.encode("grasp", float("nan"))


@pytest.mark.parametrize(
    "bad,match",
    [
        (np.zeros(3), "shape"),
        (np.full(25, np.nan), "NaN or inf"),
        (np.r_[np.zeros(24), np.inf], "NaN or inf"),
        ("not an action", "cannot be converted"),
    ],
)
def test_decode_rejects_bad_actions(bad, match):
    codec = ActionCodec(build_specs(MW.primitive_set, MW.low_level_steps, MW.move_range))
    with pytest.raises(ValueError, match=match):
        codec.decode(bad)


def test_decode_clips_out_of_range_values():
    codec = ActionCodec(build_specs(MW.primitive_set, MW.low_level_steps, MW.move_range))
    a = codec.encode("lift", 0.3)
    big = a.copy()
    big[codec.arg_slices[codec.index("lift")]] = 7.0
    assert codec.decode(big)[1][0] == pytest.approx(0.3)


def test_unknown_primitive_in_set_lists_known():
    with pytest.raises(ValueError, match="known:.*top_grasp"):
        build_specs(["grasp", "fly"], MW.low_level_steps, MW.move_range)
    with pytest.raises(ValueError, match="dummy"):
        build_specs(["grasp"], MW.low_level_steps, MW.move_range, dummy="9dof")
