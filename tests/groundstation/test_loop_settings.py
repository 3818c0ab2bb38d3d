"""One home per setting: the domain's settings refuse values naming their own parameters,
the config layer names the TOML key, and a result Dataset records the loop's settings as
their fields declare."""

from __future__ import annotations

import math

import pytest

from flowfleet.aircraft.pid import PIDGains
from flowfleet.config.scenarios import load_scenario
from flowfleet.config.schema.groundstation import LinkTable, LoopTable, PIDTable
from flowfleet.core.errors import ConfigError
from flowfleet.groundstation.link import LinkConfig, LossModel, Outage
from flowfleet.groundstation.settings import LoopConfig, ObserverSettings, loop_attrs


@pytest.mark.parametrize("kwargs, field", [
    ({"rate": 0.0}, "rate"), ({"wind": "guess"}, "wind"), ({"wind": "observer"}, "observer"),
    ({"bank_max": 2.0}, "bank_max"), ({"on_stale": "drift"}, "on_stale"),
    ({"loiter_mode": "hover"}, "loiter_mode"), ({"compensation": "smith"}, "compensation"),
    ({"stale_after": 0.0}, "stale_after"), ({"loiter_after": 0.5}, "loiter_after"),
    ({"uplink_delay": -1.0}, "uplink_delay"), ({"retabulate": math.inf}, "retabulate"),
])
def test_loop_config_names_its_own_parameter(kwargs, field):
    with pytest.raises(ConfigError) as info:
        LoopConfig(**kwargs)
    assert info.value.field == field


def test_loop_config_takes_keywords_only():
    with pytest.raises(TypeError):
        LoopConfig(3.0)  # type: ignore[misc]


def test_the_config_layer_names_the_toml_key():
    """What a built setting still refuses is reported under its TOML path (the tables'
    own validation comes first: model_construct skips it here)."""
    cases = [
        (lambda: LoopTable.model_construct(loiter_mode="hover").build(0.0), "loop.loiter_mode",
         "'hover'"),
        (lambda: LoopTable.model_construct(rate=-1.0).build(0.0), "loop.rate", "> 0 Hz"),
        (lambda: LoopTable().build(-1.0), "link.uplink_latency", ">= 0"),
        (lambda: PIDTable.model_construct(K_P=-1.0).build(), "loop.pid.K_P", ">= 0"),
        (lambda: LinkTable.model_construct(rate=0.0).build(), "link.rate", "> 0 Hz"),
    ]
    for make, field, text in cases:
        with pytest.raises(ConfigError) as info:
            make()
        assert info.value.field == field and text in info.value.message


def test_loiter_mode_is_refused_under_its_toml_key():
    cfg = load_scenario("hil7.9")
    with pytest.raises(ConfigError, match=r"loop\.loiter_mode.*'hover'") as info:
        cfg.with_value("loop.loiter_mode", "hover")
    assert "rtl" in str(info.value)
    with pytest.raises(ConfigError) as info:
        LoopTable.model_construct(loiter_mode="hover").build(0.0)
    assert str(info.value) == ("loop.loiter_mode: must be one of ['loiter', 'rtl'], got "
                               "'hover'")


def test_link_parts_name_their_own_parameters():
    for make, field in [(lambda: LinkConfig(rate=0.0), "rate"),
                        (lambda: LossModel("burst"), "kind"),
                        (lambda: LossModel("bernoulli", p=2.0), "p"),
                        (lambda: Outage(-1.0, 2.0), "start"), (lambda: Outage(5.0, 5.0), "end"),
                        (lambda: PIDGains(alpha=1.0), "alpha")]:
        with pytest.raises(ConfigError) as info:
            make()
        assert info.value.field == field


def test_loop_attrs_are_the_recorded_fields():
    config = LoopConfig(rate=4.0, wind="observer", bank_max=math.radians(25.0),
                        pid=PIDGains(K_P=0.4, K_D=0.2), loiter_after=math.inf,
                        observer=ObserverSettings(2.0, 1.0, 0.1))
    attrs = loop_attrs(config)
    expected = {
        "loop_rate": 4.0, "wind_source": "observer", "bank_max_deg": 25.0,
        "pid_K_P": 0.4, "pid_K_D": 0.2, "pid_K_I": 1.0, "pid_alpha": 0.5,
        "pid_smoothing": "printed", "pid_derivative": "filtered",
        "pid_derivative_time": 0.5, "anti_windup": 1, "stale_after": 1.0,
        "loiter_after": -1.0, "on_stale": "hold", "compensation": "none", "retabulate": 10.0,
        "observer_K1": 2.0, "observer_K2": 1.0, "observer_Omega": 0.1,
    }
    assert list(attrs.items()) == list(expected.items())   # values and order
    assert "observer_K1" not in loop_attrs(LoopConfig())
    assert type(attrs["anti_windup"]) is int
