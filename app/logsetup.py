"""One logging configuration for the console (``tetherctl serve`` / ``demo``): timestamps,
levels, logger names, on stderr; ``--log-level``; JSON lines optional (``--log-json``).

uvicorn's own loggers (``uvicorn.error``, ``uvicorn.access``) go through the same handler, and
that handler redacts credentials in URLs: the browser's websockets carry ``?token=`` (and the
3D view's frame ``?ticket=``), which uvicorn's access and websocket lines would otherwise write
into the container's log.
"""

from __future__ import annotations

import json
import logging
import logging.config
import re
import time
from typing import Any

LEVELS = ("debug", "info", "warning", "error", "critical")
# a query parameter that carries a credential: its value is replaced by "***"
SECRET_PARAMETER = re.compile(r"(?i)([?&](?:token|ticket|access_token)=)[^&\s\"']*")
REDACTED = r"\1***"


def redact(text: str) -> str:
    return SECRET_PARAMETER.sub(REDACTED, text)


class RedactSecrets(logging.Filter):
    """Credentials in query strings out of the message and its string arguments."""

    def filter(self, record: logging.LogRecord) -> bool:
        if isinstance(record.msg, str):
            record.msg = redact(record.msg)
        if isinstance(record.args, tuple):
            record.args = tuple(redact(a) if isinstance(a, str) else a for a in record.args)
        elif isinstance(record.args, dict):
            record.args = {
                k: redact(v) if isinstance(v, str) else v for k, v in record.args.items()
            }
        return True


class JsonLines(logging.Formatter):
    """One JSON object per line: time (UTC, ISO 8601), level, logger, message[, exc]."""

    def format(self, record: logging.LogRecord) -> str:
        out: dict[str, Any] = {
            "time": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(record.created))
            + f".{int(record.msecs):03d}Z",
            "level": record.levelname,
            "logger": record.name,
            "message": record.getMessage(),
        }
        if record.exc_info:
            out["exc"] = self.formatException(record.exc_info)
        return json.dumps(out, ensure_ascii=False)


def logging_config(level: str = "info", json_lines: bool = False) -> dict[str, Any]:
    """The dictConfig of the console (also what uvicorn gets: it adds nothing of its own)."""
    if level.lower() not in LEVELS:
        raise ValueError(f"log level must be one of {', '.join(LEVELS)}, got {level!r}")
    lvl = level.upper()
    formatter: dict[str, Any] = (
        {"()": JsonLines}
        if json_lines
        else {
            "format": "%(asctime)s.%(msecs)03d %(levelname)-7s %(name)s: %(message)s",
            "datefmt": "%Y-%m-%dT%H:%M:%S",
        }
    )
    return {
        "version": 1,
        "disable_existing_loggers": False,
        "filters": {"redact": {"()": RedactSecrets}},
        "formatters": {"console": formatter},
        "handlers": {
            "stderr": {
                "class": "logging.StreamHandler",
                "stream": "ext://sys.stderr",
                "formatter": "console",
                "filters": ["redact"],
            }
        },
        "root": {"level": lvl, "handlers": ["stderr"]},
        "loggers": {
            name: {"level": lvl, "handlers": [], "propagate": True}
            for name in ("uvicorn", "uvicorn.error", "uvicorn.access")
        },
    }


def configure_logging(level: str = "info", json_lines: bool = False) -> None:
    logging.config.dictConfig(logging_config(level, json_lines))
