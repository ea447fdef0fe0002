"""GET/PUT/PATCH /config: the controller's gains and limits, validated, applied between two ticks
and persisted atomically with a version number (optimistic concurrency: an edit names the
version it starts from and gets 409 when somebody else changed it first).

The body schema is generated from the core's dataclasses (controller/config.py): the same field
types, so pydantic enforces, and OpenAPI shows, the bounds declared there once. The rules:

* complete documents only: a PUT carries every field (no silent defaults); PATCH is an RFC 7396
  merge patch onto the current configuration, and its result obeys the same rules;
* strict types: ``"3"`` is not a number, ``2048.0`` is not an integer, ``true`` is not a number;
* the facts of the rig (fields marked ``SET_BY_RIG``: the feeder, the loop rate) cannot change:
  422 ``set by the rig; edit the rig file``;
* then the core's own rules between fields (``ControllerConfig.__post_init__``).

The persisted file is read back at start with the same rules (:func:`validate_config`).
"""

# no `from __future__ import annotations`: the body models are local classes FastAPI must see
import dataclasses
import typing
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Annotated, Any, TypedDict, TypeVar

from fastapi import APIRouter
from fastapi.exceptions import RequestValidationError
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, create_model

from app.api.auth import Principal
from app.api.deps import Console, ConsoleDep, OperatorDep, PrincipalDep
from app.api.errors import CommandRefused, InvalidValue, TickTimeout
from app.api.schemas import ConfigOut, ErrorOut
from controller.config import ControllerConfig, declared_bounds, set_by_rig

if TYPE_CHECKING:  # pragma: no cover - typing only
    from _typeshed import DataclassInstance

C = TypeVar("C", bound="DataclassInstance")
JSONObject = dict[str, object]  # a decoded JSON object

RIG_FACT = "set by the rig; edit the rig file (or the simulated scenario)"
_STRICT = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class ConfigError(TypedDict):
    """One broken rule, pydantic-style: ``loc`` relative to the document."""

    loc: tuple[str | int, ...]
    msg: str
    type: str


class ConfigRefused(ValueError):  # noqa: N818 - a refusal, like errors.CommandRefused
    """A configuration document broke a rule; ``errors`` name each (:class:`ConfigError`);
    ``str()`` is one line."""

    def __init__(self, errors: list[ConfigError]) -> None:
        self.errors = errors
        super().__init__(
            "; ".join(f"{'.'.join(map(str, e['loc'])) or 'config'}: {e['msg']}" for e in errors)
        )


def config_dict(adapter: TypeAdapter[C], config: C) -> JSONObject:
    """The configuration as its JSON document."""
    out = adapter.dump_python(config, mode="json")
    return out if isinstance(out, dict) else {"value": out}


def _section(hint: object) -> "type[DataclassInstance] | None":
    """The dataclass a field's annotation names (``Annotated`` unwrapped), if it is one."""
    base = typing.get_args(hint)[0] if typing.get_origin(hint) is Annotated else hint
    return base if isinstance(base, type) and dataclasses.is_dataclass(base) else None


def document_model(cls: "type[DataclassInstance]", *, rig_section: bool = False) -> type[BaseModel]:
    """A strict pydantic model of the dataclass ``cls`` with every field required; each field
    keeps the dataclass's own annotation, so its declared bounds are pydantic's."""
    hints = typing.get_type_hints(cls, include_extras=True)
    rig = set_by_rig(cls)
    bounds = declared_bounds(cls)
    # (type expression, FieldInfo) pairs; Any: mypy checks a **dict against every keyword
    fields: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        section = _section(hints[f.name])
        is_rig = rig_section or f.name in rig
        if section is not None:
            sub = document_model(section, rig_section=is_rig)
            fields[f.name] = (sub, Field(description=RIG_FACT if is_rig else None))
            continue
        why = bounds[f.name].why if f.name in bounds else ""
        desc = "; ".join(x for x in (RIG_FACT if is_rig else "", why) if x) or None
        fields[f.name] = (hints[f.name], Field(description=desc))
    model: type[BaseModel] = create_model(
        cls.__name__, __config__=_STRICT, __doc__=cls.__doc__, **fields
    )
    return model


def _build(cls: type[C], values: Mapping[str, object]) -> C:
    """The dataclass tree of a validated document (the dataclasses check their own rules)."""
    hints = typing.get_type_hints(cls, include_extras=True)
    kwargs: JSONObject = {}
    for f in dataclasses.fields(cls):
        section = _section(hints[f.name])
        v = values[f.name]
        if section is not None:
            assert isinstance(v, Mapping)  # a validated document: a section is an object
            kwargs[f.name] = _build(section, v)
        else:
            kwargs[f.name] = v
    return cls(**kwargs)


def _rig_changes(
    cls: "type[DataclassInstance]", new: object, old: object, prefix: tuple[str, ...] = ()
) -> list[ConfigError]:
    """The facts of the rig that ``new`` changes from ``old`` (each a :class:`ConfigError`)."""
    out: list[ConfigError] = []
    rig = set_by_rig(cls)
    for f in dataclasses.fields(cls):
        a, b = getattr(new, f.name), getattr(old, f.name)
        loc = (*prefix, f.name)
        if dataclasses.is_dataclass(b) and not isinstance(b, type):  # a section
            if f.name in rig:
                for g in dataclasses.fields(b):
                    x, y = getattr(a, g.name), getattr(b, g.name)
                    if x != y:
                        msg = f"{RIG_FACT}: the rig has {y!r}, not {x!r}"
                        out.append({"loc": (*loc, g.name), "msg": msg, "type": "set_by_rig"})
            else:
                out.extend(_rig_changes(type(b), a, b, loc))
        elif f.name in rig and a != b:
            msg = f"{RIG_FACT}: the rig has {b!r}, not {a!r}"
            out.append({"loc": loc, "msg": msg, "type": "set_by_rig"})
    return out


class ConfigRules(typing.Generic[C]):
    """Every rule a configuration document must pass, for one configuration class."""

    def __init__(self, config_type: type[C]) -> None:
        self.config_type = config_type
        self.model = document_model(config_type)

    def parse(self, data: object, rig: C | None = None) -> C:
        """The configuration of a complete JSON document; ``rig`` (the running configuration)
        supplies the facts of the rig. Raises :class:`ConfigRefused`."""
        try:
            doc = self.model.model_validate(data)
        except ValidationError as exc:
            raise ConfigRefused(
                [{"loc": e["loc"], "msg": e["msg"], "type": e["type"]} for e in exc.errors()]
            ) from None
        values = doc.model_dump()
        if rig is not None:
            # compare the document's facts before the dataclasses run their own rules
            changed = _rig_changes(self.config_type, doc, rig)
            if changed:
                raise ConfigRefused(changed)
        try:
            return _build(self.config_type, values)
        except ValueError as exc:
            raise ConfigRefused([{"loc": (), "msg": str(exc), "type": "value_error"}]) from None


def merge_patch(target: object, patch: object) -> object:
    """RFC 7396 JSON merge patch: objects merge member by member, null removes, else replace."""
    if not isinstance(patch, dict):
        return patch
    out: JSONObject = dict(target) if isinstance(target, dict) else {}
    for key, value in patch.items():
        if value is None:
            out.pop(key, None)
        else:
            out[key] = merge_patch(out.get(key), value)
    return out


def _as_request_error(exc: ConfigRefused) -> RequestValidationError:
    return RequestValidationError([{**e, "loc": ("body", "config", *e["loc"])} for e in exc.errors])


def build_router(config_type: type[ControllerConfig]) -> APIRouter:
    """Routes typed by the core's configuration class (its fields become the schema)."""
    router = APIRouter(tags=["config"])
    adapter: TypeAdapter[ControllerConfig] = TypeAdapter(config_type)
    rules = ConfigRules(config_type)
    version_field = (int, Field(ge=0, le=2**62, description="The version this edit starts from."))
    body_model: type[BaseModel] = create_model(
        "ConfigIn",
        __config__=_STRICT,
        version=version_field,
        config=(rules.model, Field(description="The complete controller configuration.")),
    )
    patch_model: type[BaseModel] = create_model(
        "ConfigPatchIn",
        __config__=_STRICT,
        version=version_field,
        config=(
            dict[str, Any],
            Field(description="RFC 7396 merge patch of the fields to change."),
        ),
    )
    answers: dict[int | str, dict[str, object]] = {
        409: {"model": ErrorOut, "description": "Version conflict or lease held"},
        422: {"description": "Invalid configuration (field named)"},
    }

    @router.get("/config", response_model=ConfigOut, summary="Controller gains and limits")
    def get_config(console: ConsoleDep, who: PrincipalDep) -> ConfigOut:
        del who
        return ConfigOut(
            version=console.config_store.version,
            config=config_dict(adapter, console.runtime.config()),
        )

    async def apply(
        console: Console,
        who: Principal,
        version: int,
        audit_body: JSONObject,
        document: JSONObject | Callable[[JSONObject], object],
    ) -> ConfigOut:
        """Lease, version, the rules, the core, then persist; every refusal audited.
        ``document``: complete, or a patch (a function of the configuration in force)."""
        store = console.config_store
        async with store.lock:
            try:
                console.lease.ensure(who)
                store.check_version(version)
            except Exception as exc:
                await console.audit.arecord(who, "config", audit_body, False, 409, str(exc))
                raise
            running = console.runtime.config()
            # a patch: merged onto the configuration now in force
            doc = document(config_dict(adapter, running)) if callable(document) else document
            try:
                config = rules.parse(doc, running)
            except ConfigRefused as exc:
                await console.audit.arecord(who, "config", audit_body, False, 422, str(exc))
                raise _as_request_error(exc) from None
            try:
                result = await console.runtime.update_config(config)
            except TimeoutError:
                await console.audit.arecord(who, "config", audit_body, False, 503, "timeout")
                raise TickTimeout("the control loop did not apply the config in time") from None
            if not result.accepted:
                await console.audit.arecord(who, "config", audit_body, False, 422, result.reason)
                if "not running" in result.reason:
                    raise CommandRefused(result.reason)
                raise InvalidValue(("config",), result.reason)
            as_dict = config_dict(adapter, config)
            store.save(version + 1, as_dict)
            await console.audit.arecord(who, "config", {**audit_body, "config": as_dict}, True, 200)
            return ConfigOut(version=store.version, config=as_dict)

    @router.put(
        "/config",
        response_model=ConfigOut,
        responses=answers,
        summary="Replace the configuration (complete document; applied between ticks, persisted)",
    )
    async def put_config(body: body_model, console: ConsoleDep, who: OperatorDep) -> ConfigOut:  # type: ignore[valid-type]
        version: int = body.version  # type: ignore[attr-defined]
        document = body.config.model_dump()  # type: ignore[attr-defined]
        return await apply(console, who, version, {"version": version}, document)

    @router.patch(
        "/config",
        response_model=ConfigOut,
        responses=answers,
        summary="Change some fields (RFC 7396 merge patch onto the current configuration)",
        openapi_extra={
            "requestBody": {
                "content": {
                    "application/merge-patch+json": {
                        "schema": {"$ref": "#/components/schemas/ConfigPatchIn"}
                    }
                }
            }
        },
    )
    async def patch_config(
        body: patch_model,  # type: ignore[valid-type]
        console: ConsoleDep,
        who: OperatorDep,
    ) -> ConfigOut:
        version: int = body.version  # type: ignore[attr-defined]
        patch: JSONObject = body.config  # type: ignore[attr-defined]
        audit_body = {"version": version, "patch": patch}
        return await apply(
            console, who, version, audit_body, lambda current: merge_patch(current, patch)
        )

    return router


def validate_config(config_type: type[C], data: object, rig: C | None = None) -> C:
    """A persisted configuration back into the core's type, by the rules of PUT
    (:class:`ConfigRefused`, a ValueError with a one-line message, when it breaks one)."""
    return ConfigRules(config_type).parse(data, rig)


__all__ = [
    "ConfigRefused",
    "ConfigRules",
    "ValidationError",
    "build_router",
    "config_dict",
    "merge_patch",
    "validate_config",
]
