"""An external run's actors and evaluator refuse an env whose action box is not the config's."""

from types import SimpleNamespace

import numpy as np
import pytest

from hiu_actor.__main__ import _check_action_box


def _spec(low, high):
    return SimpleNamespace(
        id="gymnasium:Reacher-v5",
        action_low=np.asarray(low, np.float32),
        action_high=np.asarray(high, np.float32),
    )


def test_the_configs_box_passes_and_another_is_refused_in_one_line():
    run_env = {"action_low": [-1.0, -1.0], "action_high": [1.0, 1.0]}
    _check_action_box(run_env, _spec([-1, -1], [1, 1]))
    with pytest.raises(ValueError) as e:
        _check_action_box(run_env, _spec([-2, -2], [2, 2]))
    assert str(e.value) == (
        "env gymnasium:Reacher-v5 has action_low [-2.0, -2.0], the run's config says [-1.0, -1.0]"
    )
    assert "\n" not in str(e.value)
    # A box of another length is refused too (the dimension check names it first elsewhere).
    with pytest.raises(ValueError):
        _check_action_box(run_env, _spec([-1], [1]))


def test_values_equal_at_f32_precision_pass():
    # 0.1 is not exact in f32: the config's 0.1 and the env's float32(0.1) are the same box.
    run_env = {"action_low": [-0.1], "action_high": [0.1]}
    _check_action_box(run_env, _spec([-0.1], [0.1]))
