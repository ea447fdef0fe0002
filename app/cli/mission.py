"""``tetherctl mission schema|validate|run``: scripted missions from the command line.

* ``schema`` prints the mission document's JSON schema.
* ``validate FILE`` checks a mission file offline (errors name ``steps[i] (action).field``).
* ``run FILE --url URL --token TOKEN`` takes the control lease, starts the mission through the
  REST API (httpx) and shows its progress (a tqdm bar) until it ends; Ctrl-C cancels it
  (feeder to hold). Exit code 0 when the mission completed, 1 when it failed or was cancelled.
  ``--json`` (validate, run) prints the result as one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from app.cli.common import UsageError, add_command, print_json

HELP = "scripted missions: schema, validate, run through the REST API"


def add_parser(subparsers: Any) -> None:
    parser = add_command(subparsers, "mission", HELP, run)
    sub = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    sub.add_parser("schema", help="print the mission JSON schema")
    va = sub.add_parser("validate", help="validate a mission file")
    va.add_argument("file", type=Path)
    rn = sub.add_parser("run", help="run a mission on a console through its REST API")
    rn.add_argument("file", type=Path)
    rn.add_argument("--url", default=os.environ.get("TETHER_URL", "http://127.0.0.1:8000"),
                    help="console URL (default $TETHER_URL or http://127.0.0.1:8000)")  # fmt: skip
    rn.add_argument("--token", default=os.environ.get("TETHER_OPERATOR_TOKEN"),
                    help="operator token (default $TETHER_OPERATOR_TOKEN)")  # fmt: skip
    rn.add_argument("--force-lease", action="store_true", help="take the lease from its holder")
    rn.add_argument("--poll", type=float, default=0.5, help="progress refresh period, s")
    rn.add_argument("--quiet", action="store_true", help="only the final line")
    rn.add_argument("--json", action="store_true",
                    help="the final status as JSON (the progress bar on stderr)")  # fmt: skip
    va.add_argument("--json", action="store_true", help="print the result as JSON")


def _load(path: Path) -> Any:
    from app.missions.model import MissionInvalid, load_mission

    if not path.is_file():
        raise UsageError(f"FILE: not found: {path}")
    try:
        return load_mission(path)
    except MissionInvalid as exc:
        raise UsageError(f"FILE: invalid mission: {'; '.join(exc.errors)}") from None


# [########................]  33.3%  step 2/3 wait: waiting (tqdm; the text is the description)
BAR_FORMAT = "[{bar:24}] {percentage:5.1f}%  {desc}"


def _progress_line(status: dict[str, Any]) -> str:
    detail = status["step_detail"] or status["state"]
    text = (
        f"step {status['step_index'] + 1}/{status['step_count']} {status['step_action']}: {detail}"
    )
    if status["state"] == "paused":
        text += f"  PAUSED ({status['reason']})"
    return text


def _detail(response: Any) -> str:
    try:
        d = response.json().get("detail")
    except ValueError:
        return str(response.text)[:200]
    return "; ".join(d) if isinstance(d, list) and all(isinstance(x, str) for x in d) else str(d)


def run_mission(
    url: str,
    token: str,
    mission: dict[str, Any],
    *,
    force_lease: bool = False,
    poll_s: float = 0.5,
    out: Any = sys.stdout,
    quiet: bool = False,
    client: Any = None,
) -> dict[str, Any]:
    """Take the lease, start ``mission``, show its progress on ``out`` (a tqdm bar) until it
    ends; the final status."""
    import httpx
    from tqdm import tqdm

    headers = {
        "Authorization": f"Bearer {token}",
        "X-Tether-Session": f"tetherctl-mission-{os.getpid()}",
        "X-Tether-Name": "tetherctl mission",
    }
    own = client is None
    c = client if client is not None else httpx.Client(base_url=url, timeout=10.0)
    try:
        r = c.post("/api/v1/lease", json={"force": force_lease}, headers=headers)
        if r.status_code != 200:
            raise UsageError(f"--token: cannot take the control lease ({r.status_code}: "
                             f"{_detail(r)})")  # fmt: skip
        r = c.post("/api/v1/missions", json=mission, headers=headers)
        if r.status_code != 201:
            raise UsageError(f"FILE: the console refused the mission ({r.status_code}: "
                             f"{_detail(r)})")  # fmt: skip
        status: dict[str, Any] = r.json()
        mid = status["id"]
        bar = tqdm(total=1.0, file=out, bar_format=BAR_FORMAT, ascii=".#", disable=quiet,
                   mininterval=0.0, dynamic_ncols=False)  # fmt: skip
        shown: tuple[float, str] | None = None
        try:
            while status["state"] in ("running", "paused"):
                time.sleep(poll_s)
                r = c.get(f"/api/v1/missions/{mid}", headers=headers)  # also keeps the lease
                r.raise_for_status()
                status = r.json()
                now = (max(0.0, min(1.0, float(status["progress"]))), _progress_line(status))
                if now != shown:  # one refresh per change, as the console shows it
                    bar.n = now[0]
                    bar.set_description_str(now[1], refresh=False)
                    bar.refresh()
                    shown = now
        except KeyboardInterrupt:
            r = c.delete(f"/api/v1/missions/{mid}", headers=headers)
            status = r.json() if r.status_code == 200 else status
            status["state"] = status.get("state", "cancelled")
        finally:
            bar.close()
        c.delete("/api/v1/lease", headers=headers)
        return status
    finally:
        if own:
            c.close()


def run(args: argparse.Namespace) -> int:
    if args.action == "schema":
        from app.missions.model import mission_schema

        print(json.dumps(mission_schema(), indent=2))
        return 0
    mission = _load(args.file)
    if args.action == "validate":
        if args.json:
            print_json({"file": str(args.file), "valid": True, "name": mission.name,
                        "steps": len(mission.steps), "sim_only": mission.sim_only})  # fmt: skip
            return 0
        print(f"{args.file}: valid mission {mission.name!r}, {len(mission.steps)} steps"
              + (" (simulation only)" if mission.sim_only else ""))  # fmt: skip
        return 0
    if not args.token:
        raise UsageError("--token: required (or set TETHER_OPERATOR_TOKEN)")
    if not (args.poll > 0 and args.poll <= 10):
        raise UsageError("--poll: must be in (0, 10] s")
    import httpx

    try:
        final = run_mission(
            args.url,
            args.token,
            mission.model_dump(mode="json"),
            force_lease=args.force_lease,
            poll_s=args.poll,
            out=sys.stderr if args.json else sys.stdout,
            quiet=args.quiet,
        )
    except httpx.HTTPError as exc:
        raise UsageError(f"--url: cannot reach the console at {args.url}: {exc}") from None
    state = final.get("state")
    reason = final.get("reason") or ""
    if args.json:
        print_json(final)
        return 0 if state == "completed" else 1
    print(f"mission {final.get('id')} {final.get('name')!r}: {state}"
          + (f" ({reason})" if reason else ""))  # fmt: skip
    return 0 if state == "completed" else 1
