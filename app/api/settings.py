"""Settings of the operator console: environment (`TETHER_` prefix), a TOML file, defaults.

Every setting is typed, bounded and described; the console binds to 127.0.0.1 unless told
otherwise. Priority: explicit arguments > environment > TOML file > defaults. A bad settings
file (not UTF-8, not TOML, nested too deeply, a bad value) is one line naming it.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Annotated, Any, ClassVar, Literal

from pydantic import Field, SecretStr, StringConstraints, ValidationError, model_validator
from pydantic_settings import (
    BaseSettings,
    InitSettingsSource,
    PydanticBaseSettingsSource,
    SettingsConfigDict,
)

from controller.tomlfile import TomlFileError, parse_toml

MIN_TOKEN_CHARS = 32  # 128 bits even as hex; generated tokens have 256 bits

HostName = Annotated[
    str,
    StringConstraints(
        strip_whitespace=True,
        to_lower=True,
        min_length=1,
        max_length=253,
        pattern=r"^[a-z0-9]([a-z0-9\-]{0,61}[a-z0-9])?(\.[a-z0-9]([a-z0-9\-]{0,61}[a-z0-9])?)*$",
    ),
]
Origin = Annotated[
    str,
    StringConstraints(
        strip_whitespace=True,
        to_lower=True,
        max_length=300,
        pattern=r"^https?://[a-z0-9.\-\[\]:]+(:[0-9]{1,5})?$",
    ),
]

VIEWER_PATH = "viewer/"  # the console's proxy of the 3D view (app.api.viewer), page-relative


class Settings(BaseSettings):
    """Configuration of `create_app` (web console, 3D view, loop, security)."""

    model_config = SettingsConfigDict(env_prefix="TETHER_", extra="forbid", validate_default=True)
    # the settings file's document, below the environment (load_settings reads the file)
    document: ClassVar[Mapping[str, Any]] = MappingProxyType({})

    host: str = Field(default="127.0.0.1", description="Interface the web console binds to.")
    port: int = Field(default=8000, ge=1, le=65535, description="TCP port of the web console.")
    viewer_enabled: bool = Field(default=True, description="Start the viser 3D view.")
    viewer_port: int = Field(
        default=0,
        ge=0,
        le=65535,
        description="Internal TCP port of the viser 3D view, bound on 127.0.0.1 only (0 = a free "
        "one); browsers reach the view through the console's port under /viewer/.",
    )
    viewer_url: str | None = Field(
        default=None,
        max_length=500,
        description="Where the dashboard loads the 3D view from, relative to the console's page "
        "(default viewer/: the console's own port, same tokens; relative, so it also works under "
        "BlueOS's proxy path).",
    )
    scene_rate_hz: float = Field(
        default=30.0, gt=0.0, le=30.0, allow_inf_nan=False, description="3D view refresh rate, Hz."
    )
    data_dir: Path = Field(
        default=Path("data"), description="Directory for the audit log and the persisted config."
    )
    plant: Literal["sim", "hardware"] = Field(
        default="sim", description="Simulated plant or real rig."
    )
    rig_config: Path | None = Field(default=None, description="Hardware rig configuration (serve).")
    sim_seed: int = Field(default=0, ge=0, le=2**32 - 1, description="Seed of the simulated plant.")
    sim_usv: bool = Field(
        default=False,
        description="Simulated plant: the feeder rides a USV (issue 14) instead of a fixed place.",
    )
    loop_hz: float = Field(
        default=25.0, ge=1.0, le=200.0, allow_inf_nan=False, description="Control loop rate, Hz."
    )
    loop_spin_s: float = Field(
        default=0.0,
        ge=0.0,
        le=0.01,
        allow_inf_nan=False,
        description="Busy-wait this long before each tick for wake-up precision (CPU for "
        "jitter; 0 = plain asyncio sleeps).",
    )
    loop_isolation: Literal["process", "thread"] = Field(
        default="process",
        description="The control loop in a process of its own (its own GIL and heap: nothing "
        "the web side runs delays a tick) or in a thread of the web process "
        "(docs/runtime.md, 'Isolation').",
    )
    loop_rt_priority: int = Field(
        default=10,
        ge=0,
        le=99,
        description="SCHED_FIFO priority of the loop (with loop_isolation=process: its whole "
        "process, whose work the tick rate bounds); 0 = the default scheduler. Needs root or "
        "CAP_SYS_NICE (docker: --cap-add SYS_NICE); refused, it warns and keeps the default "
        "scheduler. Without it a loaded machine delays ticks by 100 ms and more "
        "(docs/runtime.md, 'Isolation').",
    )
    ws_rate_hz: float = Field(
        default=25.0,
        gt=0.0,
        le=100.0,
        allow_inf_nan=False,
        description="Telemetry websocket frame rate, Hz (newest value wins).",
    )
    operator_token: SecretStr | None = Field(
        default=None, description="Bearer token of the operator role (generated when unset)."
    )
    viewer_token: SecretStr | None = Field(
        default=None,
        description="Bearer token of the read-only viewer role (generated when unset).",
    )
    lease_timeout_s: float = Field(
        default=5.0,
        ge=0.5,
        le=600.0,
        allow_inf_nan=False,
        description="A control lease whose websocket is silent this long is released (hold).",
    )
    release_confirm_s: float = Field(
        default=5.0,
        ge=1.0,
        le=60.0,
        allow_inf_nan=False,
        description="How long an armed cable release waits for its confirmation, s.",
    )
    command_timeout_s: float = Field(
        default=1.0, gt=0.0, le=30.0, allow_inf_nan=False, description="Wait for the tick, s."
    )
    record: bool = Field(
        default=True,
        description="Record every tick and command to data_dir/recordings.sqlite3.",
    )
    static_dir: Path | None = Field(
        default=None,
        description="Dashboard files (default: the installed package's copy of static/).",
    )
    allowed_hosts: list[HostName] = Field(
        default_factory=list,
        max_length=64,
        description="Host names the console answers to besides IP literals, localhost and "
        "this machine's name (e.g. blueos.local); any other Host header is refused (400), "
        "which defeats DNS rebinding.",
    )
    allowed_origins: list[Origin] = Field(
        default_factory=list,
        max_length=64,
        description="Browser origins besides the console's own that may open its websockets "
        "and send it commands (e.g. http://blueos.local for BlueOS, Cockpit's origin).",
    )
    frame_ancestors: list[Origin] = Field(
        default_factory=list,
        max_length=64,
        description="Origins that may embed the console in a frame besides its own "
        "(BlueOS, Cockpit); sent as the CSP frame-ancestors directive.",
    )

    @model_validator(mode="after")
    def _tokens_differ(self) -> Settings:
        op, vw = self.operator_token, self.viewer_token
        if op is not None and vw is not None and op.get_secret_value() == vw.get_secret_value():
            raise ValueError("operator_token and viewer_token must differ")
        for name, tok in (("operator_token", op), ("viewer_token", vw)):
            if tok is not None and len(tok.get_secret_value()) < MIN_TOKEN_CHARS:
                raise ValueError(
                    f"{name}: at least {MIN_TOKEN_CHARS} characters (128 bits); generate one "
                    "with: python -c 'import secrets; print(secrets.token_urlsafe(32))'"
                )
        return self

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        return (init_settings, env_settings, InitSettingsSource(settings_cls, dict(cls.document)))

    def with_tokens(self) -> Settings:
        """A copy with both tokens set (random ones where unset)."""
        updates: dict[str, object] = {}
        if self.operator_token is None:
            updates["operator_token"] = SecretStr(secrets.token_urlsafe(32))
        if self.viewer_token is None:
            updates["viewer_token"] = SecretStr(secrets.token_urlsafe(32))
        return self.model_copy(update=updates) if updates else self

    @property
    def browser_host(self) -> str:
        return "127.0.0.1" if self.host in ("0.0.0.0", "::", "") else self.host

    def console_url(self, token: str | None = None) -> str:
        base = f"http://{self.browser_host}:{self.port}/"
        return f"{base}?token={token}" if token else base

    def resolved_viewer_url(self) -> str:
        return self.viewer_url or VIEWER_PATH


class SettingsError(ValueError):
    """Settings that cannot be used; ``str(exc)`` is one line, starting with the file's name
    when the problem is the file or one of its values."""


def load_settings(toml_file: Path | None = None, **overrides: Any) -> Settings:
    """Settings from a TOML file (optional), the environment and explicit overrides (any
    field's value, validated by the model: hence Any); raises :class:`SettingsError`
    (FileNotFoundError when the file is missing)."""
    doc: dict[str, Any] = {}
    if toml_file is not None:
        if not toml_file.is_file():
            raise FileNotFoundError(f"settings file not found: {toml_file}")
        try:
            doc = parse_toml(toml_file.read_bytes(), str(toml_file))
        except OSError as exc:
            raise SettingsError(f"{toml_file}: cannot read: {exc.strerror or exc}") from None
        except TomlFileError as exc:
            raise SettingsError(str(exc)) from None

    class _FromFile(Settings):
        document = doc

    try:
        return _FromFile(**overrides)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = ".".join(map(str, err["loc"]))
        name = str(err["loc"][0]) if err["loc"] else ""
        in_env = any(key.upper() == f"TETHER_{name}".upper() for key in os.environ)
        where = f"{toml_file}: " if name in doc and name not in overrides and not in_env else ""
        raise SettingsError(f"{where}{field + ': ' if field else ''}{err['msg']}") from None
