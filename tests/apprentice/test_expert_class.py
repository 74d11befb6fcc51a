"""`[expert] policy = "linear" | "mlp"`, `hidden` and `seed`: checked with the config, one line naming
the file, the section and the key."""

from __future__ import annotations

import pytest

from apprentice.config import config_from_dict, defaults
from sumo_net.errors import InputError


def test_the_default_is_the_papers_linear_class():
    assert defaults()["expert"] == {"fit_on": "good", "policy": "linear", "hidden": [64, 16], "seed": 0}


def test_an_mlp_expert_is_accepted():
    config = config_from_dict({"expert": {"policy": "mlp", "hidden": [32], "seed": 3}}, "x.toml")
    assert config["expert"]["policy"] == "mlp" and config["expert"]["hidden"] == [32]


@pytest.mark.parametrize(
    ("values", "key"),
    [
        ({"policy": "cnn"}, "policy"),
        ({"policy": 1}, "policy"),
        ({"hidden": [0, 64]}, "hidden"),
        ({"hidden": []}, "hidden"),
        ({"hidden": [64.5]}, "hidden"),
        ({"seed": -1}, "seed"),
    ],
)
def test_bad_expert_class_values_are_one_line_naming_the_key(values, key):
    with pytest.raises(InputError) as error:
        config_from_dict({"expert": values}, "bad.toml")
    message = str(error.value)
    assert "\n" not in message and message.startswith("bad.toml: [expert]") and key in message, message
