"""Test-wide environment: the console's clients in tests call it ``testserver`` (Starlette's
TestClient), so that name is an allowed Host for every console the tests build, exactly as an
operator would allow ``blueos.local``. Tests of the Host check pass their own list."""

from __future__ import annotations

import os

os.environ.setdefault("TETHER_ALLOWED_HOSTS", '["testserver"]')
