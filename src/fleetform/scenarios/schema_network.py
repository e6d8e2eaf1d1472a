"""The ``[network]`` table of a scenario file: the ground station's architecture, rates, failsafe
times and link impairments (built into :class:`fleetform.station.network.NetworkConfig`;
documented in docs/station.md).

```toml
[network]
mode = "split"              # or "central"
control_rate = 100.0        # Hz
[network.uplink]            # vehicle → station; also downlink, localization
loss = 0.3
delay = 0.01
jitter = 0.002
[network.agents.uav2.downlink]
blackouts = [[2.0, 30.0]]   # no commands reach uav2 from t = 2 s
```
"""

from __future__ import annotations

import dataclasses

from pydantic import BaseModel, ConfigDict, ValidationError

from ..errors import ParameterError
from ..station.network import LinkImpairment, NetworkConfig

__all__ = ["LinkModel", "NetworkModel", "network_from_model", "network_out"]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


class LinkModel(_Strict):
    """``[network.uplink]``, ``[network.downlink]``, ``[network.localization]``,
    ``[network.agents.NAME.uplink|downlink]``: see :class:`LinkImpairment`."""

    loss: float | None = None
    delay: float | None = None
    jitter: float | None = None
    reorder: float | None = None
    reorder_delay: float | None = None
    duplicate: float | None = None
    blackouts: list[list[float]] | None = None


class AgentLinksModel(_Strict):
    uplink: LinkModel | None = None
    downlink: LinkModel | None = None


class NetworkModel(_Strict):
    """``[network]``: see :class:`NetworkConfig` for every field's meaning and default."""

    mode: str | None = None
    control_rate: float | None = None
    imu_rate: float | None = None
    port: int | None = None
    hold_after: float | None = None
    land_after: float | None = None
    descent_rate: float | None = None
    lost_after: float | None = None
    localization_timeout: float | None = None
    signing_window: float | None = None
    command_wait: float | None = None
    thrust_full_scale: float | None = None
    torque_full_scale: float | None = None
    ground: float | None = None
    seed: int | None = None
    uplink: LinkModel | None = None
    downlink: LinkModel | None = None
    localization: LinkModel | None = None
    agents: dict[str, AgentLinksModel] | None = None


def _given(m: BaseModel | None) -> dict:
    return {} if m is None else {k: v for k, v in m.model_dump().items() if v is not None}


def _link(m: LinkModel | None) -> LinkImpairment:
    g = _given(m)
    if "blackouts" in g:
        g["blackouts"] = tuple(tuple(w) for w in g["blackouts"])
    return LinkImpairment(**g)


def network_from_model(raw: dict | None, names=None) -> NetworkConfig | None:
    """The validated :class:`NetworkConfig` of a file's ``[network]`` table (None when absent)."""
    if raw is None:
        return None
    try:
        m = NetworkModel.model_validate(raw)
    except ValidationError as exc:
        e = exc.errors(include_url=False)[0]
        path = ".".join(str(x) for x in e["loc"])
        raise ParameterError(f"network.{path}: {e['msg'].lower()}, got {e.get('input')!r}") from None
    kw = {k: v for k, v in _given(m).items() if k not in ("uplink", "downlink", "localization", "agents")}
    for k in ("uplink", "downlink", "localization"):
        kw[k] = _link(getattr(m, k))
    if m.agents:
        kw["agents"] = tuple((nm, _link(a.uplink), _link(a.downlink)) for nm, a in m.agents.items())
    net = NetworkConfig(**kw)
    net.validate(names)
    return net


def _link_out(link: LinkImpairment) -> dict:
    d = dataclasses.asdict(link)
    d["blackouts"] = [list(w) for w in link.blackouts]
    return d


def network_out(net: NetworkConfig) -> dict:
    """The ``[network]`` table of ``net`` (every field written: the file states what runs)."""
    out = {f.name: getattr(net, f.name) for f in dataclasses.fields(net)}
    for k in ("uplink", "downlink", "localization"):
        out[k] = _link_out(getattr(net, k))
    out["agents"] = {nm: {"uplink": _link_out(up), "downlink": _link_out(dn)} for nm, up, dn in net.agents}
    if not out["agents"]:
        del out["agents"]
    return out
