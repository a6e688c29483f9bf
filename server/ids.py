"""The ids in paths, queries and bodies: whole numbers from 1 to 2^53 - 1.

The database stores up to 2^63 - 1, but a browser's numbers are exact only up to 2^53 - 1 (and so are the
JSON validators that read the API document). A larger number is a 422 naming the field instead of an
overflow deep in the database driver.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Path
from pydantic import Field, StrictInt

from server.input_rules import MAX_ID  # where the body rules keep it: the models need it without FastAPI

Id = Annotated[StrictInt, Field(ge=1, le=MAX_ID)]  # in a request body
TrialId = Annotated[int, Path(ge=1, le=MAX_ID, description="a trial's id")]
FishId = Annotated[int, Path(ge=1, le=MAX_ID, description="a fish's id")]
ExperimentId = Annotated[int, Path(ge=1, le=MAX_ID, description="an experiment's id")]
