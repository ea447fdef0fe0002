"""The OpenAPI document describes what the routes really return and how to authenticate."""

from __future__ import annotations

from typing import Any, get_args, get_origin, get_type_hints

from fastapi.routing import APIRoute
from fastapi.testclient import TestClient


def test_the_bearer_scheme_is_declared_so_docs_can_authorise(client: TestClient) -> None:
    spec = client.get("/openapi.json").json()
    schemes = spec["components"]["securitySchemes"]
    assert any(s["type"] == "http" and s["scheme"] == "bearer" for s in schemes.values())
    mode = spec["paths"]["/api/v1/mode"]["put"]
    assert mode["security"] and list(mode["security"][0]) == list(schemes)


def _is_model(schema: dict[str, Any]) -> bool:
    """A named model ($ref), a list of one, or a union of them (not a bare dict)."""
    if "$ref" in schema:
        return True
    if schema.get("type") == "array":
        return _is_model(schema.get("items", {}))
    options = schema.get("anyOf") or schema.get("oneOf")
    return bool(options) and all(_is_model(o) or o.get("type") == "null" for o in options)


def test_every_json_route_returns_a_declared_model(client: TestClient) -> None:
    spec = client.get("/openapi.json").json()
    untyped = []
    for path, item in spec["paths"].items():
        for method, op in item.items():
            ok = op.get("responses", {}).get("200") or op.get("responses", {}).get("201") or {}
            json_body = ok.get("content", {}).get("application/json")
            if json_body is not None and not _is_model(json_body.get("schema", {})):
                untyped.append(f"{method.upper()} {path}")
    assert untyped == []


def test_the_lease_schema_has_the_tag_not_the_session(client: TestClient) -> None:
    spec = client.get("/openapi.json").json()
    props = spec["components"]["schemas"]["LeaseView"]["properties"]
    assert "holder_tag" in props and "you_hold_it" in props and "holder_session" not in props


def _api_routes(routes: list[Any]) -> list[APIRoute]:
    """Every APIRoute, also inside included routers (FastAPI keeps those as branches)."""
    out: list[APIRoute] = []
    for route in routes:
        if isinstance(route, APIRoute):
            out.append(route)
        elif hasattr(route, "original_router"):
            out += _api_routes(route.original_router.routes)
    return out


def test_route_functions_return_models_not_dicts(client: TestClient) -> None:
    """mypy checks a route's answer only when the function returns the model itself."""
    loose = []
    routes = _api_routes(client.app.routes)  # type: ignore[attr-defined]
    assert len(routes) > 20
    for route in routes:
        if not route.include_in_schema:
            continue
        returned = get_type_hints(route.endpoint).get("return")
        if get_origin(returned) is list:
            (returned,) = get_args(returned)
        if returned is dict or get_origin(returned) is dict or returned is Any:
            loose.append(f"{sorted(route.methods)} {route.path} -> {returned}")
    assert loose == []
