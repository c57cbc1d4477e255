"""Camera stations: calibration, background image, default mask source; versioned."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query, Request, Response
from starlette.datastructures import UploadFile

from graphs.json_input import decode_json
from schemas.bounds import MAX_NAME, NO_CONTROL_PATTERN, text_problem
from schemas.errors import LoomError, NotFound
from schemas.station import MASK_SOURCES, StationCalibration, StationPublic, StationsPublic
from schemas.validation import validate_as
from service.http.api.common import ERRORS, MAX_INT, UnsupportedMediaType, media_type
from service.http.deps import SessionDep, SettingsDep, TenantDep
from service.http.offload import off_loop
from service.store import storage
from service.store.db import Station, StationVersion

__all__ = ["router"]

router = APIRouter(prefix="/stations", tags=["stations"], responses=ERRORS)

_FORM = {
    "type": "object",
    "properties": {
        "name": {
            "type": "string",
            "minLength": 1,
            "maxLength": MAX_NAME,
            "pattern": NO_CONTROL_PATTERN,
        },
        "calibration": StationCalibration.model_json_schema(),  # a JSON part
        "mask_source": {"type": "string", "enum": list(MASK_SOURCES)},
        "background": {"type": "string", "format": "binary"},
    },
    "required": ["name", "calibration"],
}
_STATION_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "multipart/form-data": {"schema": _FORM},
            "application/json": {
                "schema": {
                    "type": "object",
                    "properties": {
                        "name": {
                            "type": "string",
                            "minLength": 1,
                            "maxLength": MAX_NAME,
                            "pattern": NO_CONTROL_PATTERN,
                        },
                        "calibration": StationCalibration.model_json_schema(),
                        "mask_source": {"type": "string", "enum": list(MASK_SOURCES)},
                    },
                    "required": ["name", "calibration"],
                    "additionalProperties": False,
                }
            },
        },
    }
}


class InvalidStation(LoomError):
    """A station whose calibration, background or mask source is unusable."""

    status = 422
    title = "Invalid station"


class _Upload:
    def __init__(
        self,
        name: str,
        calibration: dict[str, Any],
        mask_source: str,
        background: bytes | None,
        location: str,
    ) -> None:
        self.name, self.calibration = name, calibration
        self.mask_source, self.background = mask_source, background
        self.location = location  # of the fields: "form" or "body"


async def _read_station(request: Request) -> _Upload:
    media = media_type(request)
    background = None
    if media in ("multipart/form-data", "application/x-www-form-urlencoded"):
        form = await request.form()
        fields: dict[str, Any] = {}
        for key in ("name", "calibration", "mask_source"):
            value = form.get(key)
            if isinstance(value, str):
                fields[key] = value
        upload = form.get("background")
        if isinstance(upload, UploadFile):
            background = await upload.read()
        if "calibration" in fields:
            fields["calibration"] = decode_json(
                fields["calibration"].encode(), error=InvalidStation
            )
        location = "form"
    elif media == "application/json":
        fields = decode_json(await request.body(), error=InvalidStation)
        if not isinstance(fields, dict):
            raise InvalidStation("expected a JSON object", field="$")
        unknown = set(fields) - {"name", "calibration", "mask_source"}
        if unknown:
            raise InvalidStation(f"unknown field {sorted(unknown)[0]!r}", field=sorted(unknown)[0])
        location = "body"
    else:
        raise UnsupportedMediaType(
            f"content type {media or 'none'!r} is not accepted; send multipart/form-data "
            "(name, calibration, mask_source, background) or application/json",
            field="content-type",
            location="header",
        )
    name = fields.get("name")
    if not isinstance(name, str) or not name.strip():
        raise InvalidStation("a station needs a name", field="name", location=location)
    problem = text_problem(name, max_length=MAX_NAME)  # as sent: a stripped "\tx" would pass
    if problem is not None:
        raise InvalidStation(f"name {problem}", field="name", location=location)
    mask_source = fields.get("mask_source", "background")
    if mask_source not in MASK_SOURCES:
        raise InvalidStation(
            f"mask_source must be one of {', '.join(MASK_SOURCES)}, got {mask_source!r}",
            field="mask_source",
            location=location,
        )
    if "calibration" not in fields:
        raise InvalidStation(
            "a station needs its calibration", field="calibration", location=location
        )
    calibration = validate_as(StationCalibration, fields["calibration"], InvalidStation)
    return _Upload(name.strip(), calibration.model_dump(), mask_source, background, location)


def _checked_background(upload: _Upload, max_pixels: int) -> bytes | None:
    """The background as PNG, checked against the calibration's image size.

    The calibration's size and the background's declared size are checked against
    ``max_pixels`` before the background is decoded; an empty or undecodable file is a 422
    naming ``background``.
    """
    import cv2

    from perception.image.io import InvalidImage, read_image

    width, height = upload.calibration["width"], upload.calibration["height"]
    if width * height > max_pixels:
        raise InvalidStation(
            f"the calibration's image is {width}×{height} px ({width * height:,} pixels), "
            f"above the limit of {max_pixels:,} pixels",
            field="calibration",
            location=upload.location,
        )
    if upload.background is None:
        if upload.mask_source == "background":
            raise InvalidStation(
                "mask_source 'background' needs a background image (form field 'background')",
                field="background",
                location="form",
            )
        return None
    try:
        image = read_image(upload.background, field="background", max_pixels=max_pixels)
    except InvalidImage as exc:
        exc.location = "form"
        raise
    height, width = image.shape[:2]
    expected = (upload.calibration["width"], upload.calibration["height"])
    if (width, height) != expected:
        raise InvalidStation(
            f"background is {width}×{height} px; the calibration says {expected[0]}×{expected[1]}",
            field="background",
            location="form",
        )
    ok, png = cv2.imencode(".png", image)
    assert ok
    return png.tobytes()


def _public(station: Station, row: StationVersion) -> StationPublic:
    return StationPublic(
        id=station.id,
        version=row.version,
        latest_version=station.latest_version,
        name=station.name,
        calibration=StationCalibration.model_validate(row.calibration),
        mask_source=row.mask_source,  # type: ignore[arg-type]
        background_url=(
            f"/v1/stations/{station.id}/background.png?version={row.version}"
            if row.background_png
            else None
        ),
        created_at=row.created_at,
    )


@router.post(
    "",
    status_code=201,
    response_model=StationPublic,
    summary="Store a station",
    openapi_extra=_STATION_BODY,
)
async def create_station(
    request: Request, session: SessionDep, tenant: TenantDep, settings: SettingsDep
) -> StationPublic:
    upload = await _read_station(request)

    def work() -> StationPublic:
        background = _checked_background(upload, settings.max_pixels)
        station, row = storage.create_station(
            session=session,
            tenant=tenant,
            name=upload.name,
            calibration=upload.calibration,
            mask_source=upload.mask_source,
            background_png=background,
        )
        return _public(station, row)

    return await off_loop(work)


@router.get("", response_model=StationsPublic, summary="List stations (paged)")
def list_stations(
    session: SessionDep,
    tenant: TenantDep,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
    offset: Annotated[int, Query(ge=0, le=MAX_INT)] = 0,
) -> StationsPublic:
    count, rows = storage.list_stations(session=session, tenant=tenant, limit=limit, offset=offset)
    return StationsPublic(count=count, items=[_public(s, v) for s, v in rows])


@router.get(
    "/{station_id}", response_model=StationPublic, summary="A station (latest or ?version=)"
)
def get_station(
    station_id: str,
    session: SessionDep,
    tenant: TenantDep,
    version: Annotated[int | None, Query(ge=1, le=MAX_INT)] = None,
) -> StationPublic:
    station, row = storage.get_station_version(
        session=session, tenant=tenant, station_id=station_id, version=version
    )
    return _public(station, row)


@router.put(
    "/{station_id}",
    status_code=201,
    response_model=StationPublic,
    summary="A new version of a station",
    openapi_extra=_STATION_BODY,
)
async def put_station(
    station_id: str,
    request: Request,
    session: SessionDep,
    tenant: TenantDep,
    settings: SettingsDep,
) -> StationPublic:
    upload = await _read_station(request)

    def work() -> StationPublic:
        storage.get_station_version(session=session, tenant=tenant, station_id=station_id)
        background = _checked_background(upload, settings.max_pixels)
        station, row = storage.new_station_version(
            session=session,
            tenant=tenant,
            station_id=station_id,
            name=upload.name,
            calibration=upload.calibration,
            mask_source=upload.mask_source,
            background_png=background,
        )
        return _public(station, row)

    return await off_loop(work)


@router.delete("/{station_id}", status_code=204, summary="Delete a station (409 while in use)")
def delete_station(
    station_id: str, session: SessionDep, tenant: TenantDep, force: bool = False
) -> Response:
    storage.delete_station(session=session, tenant=tenant, station_id=station_id, force=force)
    return Response(status_code=204)


@router.get(
    "/{station_id}/background.png",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}, "description": "The background image"}},
    summary="A station's background image",
)
def get_background(
    station_id: str,
    session: SessionDep,
    tenant: TenantDep,
    version: Annotated[int | None, Query(ge=1, le=MAX_INT)] = None,
) -> Response:
    _, row = storage.get_station_version(
        session=session, tenant=tenant, station_id=station_id, version=version
    )
    if row.background_png is None:
        raise NotFound(f"station {station_id!r} has no background", field="id", location="path")
    return Response(row.background_png, media_type="image/png")
