// The OpenAPI 3 description of /v1 and the viewer's files (served at /v1/openapi.json).
// tests/server/api_test.cpp checks that its paths and methods are exactly the server's routes; the
// openapi_lint CTest test runs `redocly lint` (recommended rules) on it.
#include <tilf/server/api_service.hpp>

#include <string>

#include "version.hpp"  // generated
#include "web_assets.hpp"

namespace tilf::server {
namespace {

// Each operation lists the answers of its own handler here; the answers of the rules every
// request passes first (the connection gate, the Host/Origin checks, the body rules) are added
// to every operation they apply to by add_gate_responses(), so they are written once.
constexpr const char* kDocument = R"json({
  "openapi": "3.0.3",
  "info": {
    "title": "tilf",
    "description": "Temporal Incident Light Fields: light changes on a durable timeline, propagated into a captured ILF by DCP; snapshots at any time t. Times are seconds since the Unix epoch. Every error is {\"error\": {\"code\", \"message\", \"field\"}}. Security (docs/api.md): with `tilf serve --token-file` every POST and DELETE needs `Authorization: Bearer TOKEN` (checked on the request head, before any body is read), and with `--protect-reads` so do GET /v1/frames and GET /v1/ilf/slice. Every request must name an allowed Host (else 421) and, when it has an Origin, an allowed origin (else 403); request heads, bodies, the time to send a request and the connections per client are bounded (431, 413, 408, 503).",
    "version": "0",
    "license": {"name": "Proprietary: no licence is granted (the repository carries no licence file)",
                "url": "http://127.0.0.1:8080/v1/openapi.json"}
  },
  "servers": [{"url": "http://127.0.0.1:8080", "description": "tilf serve's default --bind (loopback)"}],
  "components": {
    "securitySchemes": {
      "bearerAuth": {"type": "http", "scheme": "bearer",
                     "description": "The one word of tilf serve's --token-file (at least 16 bytes). The scheme name is case-insensitive."}
    },
    "parameters": {
      "t": {"name": "t", "in": "query", "schema": {"type": "number", "minimum": 0, "maximum": 9.2e9},
            "description": "Time in seconds since the Unix epoch (finite, 0 <= t <= 9.2e9, what int64 nanoseconds hold); default: the latest snapshot."},
      "id": {"name": "id", "in": "path", "required": true, "schema": {"type": "string"}},
      "camera": {"name": "camera", "in": "query", "schema": {"type": "string"}, "description": "A camera of the objects file or the room (GET /v1/scene: frames.cameras); default 'main', else the first"},
      "eye": {"name": "eye", "in": "query", "schema": {"type": "string"}, "description": "x,y,z in metres: the camera moved here (with target; a viewer's orbit or pan)"},
      "target": {"name": "target", "in": "query", "schema": {"type": "string"}, "description": "x,y,z in metres the moved camera looks at, at least 1 mm from eye"},
      "fov": {"name": "fov", "in": "query", "schema": {"type": "number", "minimum": 1, "maximum": 170}, "description": "The moved camera's vertical field of view in degrees; default the named camera's"},
      "width": {"name": "width", "in": "query", "schema": {"type": "integer", "minimum": 1, "default": 640}},
      "height": {"name": "height", "in": "query", "schema": {"type": "integer", "minimum": 1, "default": 360}, "description": "width x height at most --max-frame-pixels (default 1920x1080)"},
      "exposure": {"name": "exposure", "in": "query", "schema": {"type": "number", "default": 0, "minimum": -64, "maximum": 64}, "description": "PNG or JPEG exposure in stops"},
      "IdempotencyKey": {"name": "Idempotency-Key", "in": "header", "schema": {"type": "string", "minLength": 1, "maxLength": 128, "pattern": "^[ -~]+$"},
                         "description": "1 to 128 printable characters. A retry with the same key (and route and body) within --idempotency-window seconds (default 600) answers the first answer again and adds no event."}
    },
    "headers": {
      "Retry-After": {"description": "Seconds to wait before retrying.", "schema": {"type": "integer", "minimum": 0}}
    },
    "responses": {
      "BadRequest": {"description": "Refused: malformed JSON (malformed_json), a wrong, non-finite, out-of-range or unknown field or parameter, JSON nested deeper than 64 or with a duplicate key (invalid, field named), an unknown light (unknown_light), a slice or frame above its limit (too_large), or malformed request framing (bad_request).",
                     "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "Unauthorized": {"description": "A token is configured and Authorization: Bearer TOKEN is missing or wrong (unauthorized). For GET /v1/frames and GET /v1/ilf/slice only with --protect-reads.",
                       "headers": {"WWW-Authenticate": {"description": "Bearer", "schema": {"type": "string"}}},
                       "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "ForeignOrigin": {"description": "The Origin header names no allowed origin: http(s)://<allowed host>[:port] or an --allow-origin (forbidden_origin).",
                        "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "NotFound": {"description": "No such light or session (field id).",
                   "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "RequestTimeout": {"description": "The whole request (head and body) did not arrive within --request-timeout seconds of its first byte (request_timeout); the connection is closed.",
                         "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "Conflict": {"description": "The change's t is before the timeline's last event, or an added light's id is a present light's (conflict).",
                   "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "KeyReused": {"description": "The Idempotency-Key was used within the window for another body (idempotency_key_reused).",
                    "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "LengthRequired": {"description": "A body with neither Content-Length nor chunked framing (length_required).",
                         "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "PayloadTooLarge": {"description": "The body (declared, or decoded from chunks) is larger than --max-body bytes (payload_too_large).",
                          "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "UnsupportedMediaType": {"description": "The body's Content-Type is not application/json (parameters such as charset allowed) (unsupported_media_type).",
                               "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "MultiRange": {"description": "A Range header with more than one range (range_not_satisfiable).",
                     "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "Misdirected": {"description": "The Host header names neither the bound address and port, localhost, 127.0.0.1 or [::1] on that port, nor an --allow-host name (misdirected_request); defeats DNS rebinding.",
                      "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "TooManySessions": {"description": "--max-sessions sessions are already running (limit).",
                          "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "TooManyLights": {"description": "--max-lights lights are present, or --max-added-lights were added since the service started (limit).",
                        "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "HeaderTooLarge": {"description": "The request line and headers exceed --max-header-bytes, or there are more than --max-headers header lines (header_too_large).",
                         "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "Unavailable": {"description": "Unavailable for now: --max-connections in total or --max-connections-per-client from this address (too_many_connections; the connection is then closed); otherwise unavailable: the route's own pool full (frames and slices: render slots and queue; streams: --max-streams), a timeline commit that failed (the timeline reopens and retries by itself), or the service is stopping.",
                      "headers": {"Retry-After": {"$ref": "#/components/headers/Retry-After"}},
                      "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}}
    },
    "schemas": {
      "Error": {
        "type": "object", "required": ["error"],
        "properties": {"error": {"type": "object", "required": ["code", "message", "field"],
          "properties": {
            "code": {"type": "string", "description": "Machine-readable reason, stable across versions (docs/api.md lists them): malformed_json, invalid, unknown_light, too_large, bad_request, unauthorized, forbidden_origin, not_found, unknown_light, method_not_allowed, request_timeout, conflict, length_required, payload_too_large, unsupported_media_type, range_not_satisfiable, misdirected_request, limit, header_too_large, internal, not_implemented, unavailable, too_many_connections, cancelled, version_not_supported."},
            "message": {"type": "string", "description": "For people; never echoes file contents."},
            "field": {"type": "string", "nullable": true, "description": "JSON path, query parameter or header at fault"}}}}
      },
      "LightChange": {
        "type": "object", "required": ["id"], "additionalProperties": false,
        "description": "Only the fields given change; each is validated on its own (finite, bounded; intensity x colour x emission finite).",
        "properties": {
          "id": {"type": "string"},
          "position": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3, "description": "Inside the room (m)"},
          "direction": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3, "description": "Non-zero, finite length"},
          "tangent": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3, "description": "With direction only: a rect's width edge, not parallel to the direction. Left out, it is turned from the light's previous orientation and stored so."},
          "intensity": {"type": "number", "minimum": 0, "maximum": 1000000, "description": "emission x intensity x colour must stay finite in float"},
          "color": {"description": "RGB, or one number for all three channels",
                    "oneOf": [{"type": "array", "items": {"type": "number", "minimum": 0, "maximum": 1000}, "minItems": 3, "maxItems": 3},
                              {"type": "number", "minimum": 0, "maximum": 1000}]},
          "on": {"type": "boolean"}}
      },
      "LightState": {
        "type": "object", "required": ["lights"],
        "properties": {"lights": {"type": "array", "items": {"$ref": "#/components/schemas/LightChange"}}}
      },
      "Change": {
        "allOf": [{"$ref": "#/components/schemas/LightState"},
                  {"type": "object", "properties": {"t": {"type": "number", "minimum": 0, "maximum": 9.2e9, "description": "When it takes effect (s); default now. Never before the timeline's last event, at most --max-clock-skew seconds (default 5) past the server clock."}}}]
      },
      "Accepted": {
        "type": "object",
        "properties": {"event_id": {"type": "integer"}, "version": {"type": "integer"}, "t": {"type": "number"},
                       "id": {"type": "string", "description": "POST /v1/lights: the light added"}}
      },
      "LightDefinition": {
        "type": "object", "required": ["id", "type", "position"],
        "description": "One light in the scene format (docs/scene-format.md, lights[i]: point and spot take intensity (W/sr), rect radiance; radius, direction, cone_angle_deg, falloff, width, height, tangent, two_sided, color, on), validated as a scene's; inside the room, not inside a solid, no larger than the room. id: 1 to 64 of A-Z a-z 0-9 _ - .",
        "properties": {
          "id": {"type": "string", "minLength": 1, "maxLength": 64, "pattern": "^[A-Za-z0-9_.-]+$"},
          "type": {"type": "string", "enum": ["point", "spot", "rect"]},
          "position": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
          "t": {"type": "number", "minimum": 0, "maximum": 9.2e9, "description": "As a change's t"}}
      },
      "TimelineEvent": {
        "type": "object",
        "properties": {
          "id": {"type": "integer"}, "version": {"type": "integer"}, "t": {"type": "number"},
          "t_ns": {"type": "integer"}, "received": {"type": "number"}, "source": {"type": "string"},
          "state": {"type": "object", "description": "The event as stored: a change (a light state, as posted, with completed tangents), {\"add\": light} (the body of POST /v1/lights without t) or {\"remove\": id}"},
          "applied": {"type": "boolean"}}
      },
      "SessionRequest": {
        "type": "object", "required": ["source", "config"], "additionalProperties": false,
        "properties": {
          "source": {"type": "string", "description": "replay://PATH?pace=realtime|asap (a regular file under tilf serve --media-root, no .. escaping it; without --media-root replay is refused), v4l2:///dev/videoN?... (V4L2 character devices only), libcamera://ID (a camera id)"},
          "config": {"type": "object", "description": "Tracking config (docs/tracking.md)"},
          "max_frames": {"type": "integer", "minimum": 0},
          "exposure": {"type": "number", "minimum": 0.000001, "maximum": 1000000}}
      },
      "Session": {
        "type": "object",
        "properties": {
          "id": {"type": "string"}, "source": {"type": "string"},
          "state": {"type": "string", "enum": ["running", "finished", "stopped", "failed"]},
          "error": {"type": "string"}, "frames": {"type": "integer"}, "changes": {"type": "integer"},
          "rejected": {"type": "integer"}, "lost": {"type": "integer"}, "found": {"type": "integer"},
          "fps": {"type": "number"}, "started": {"type": "number"}, "ended": {"type": "number", "nullable": true},
          "lost_lights": {"type": "array", "items": {"type": "string"}},
          "owner": {"type": "string", "description": "Replicas on one PostgreSQL timeline: the replica running the session (host/tag); its figures are at most about a second old on the others. Absent on a service alone."}}
      }
    }
  },
  "paths": {
    "/v1/health": {
      "get": {"operationId": "getHealth", "summary": "Liveness, version, timeline length and applied snapshot version.",
              "description": "503 with \"timeline\": \"failing\" while timeline commits fail (until the timeline has recovered).",
              "security": [{}],
              "responses": {"200": {"description": "OK", "content": {"application/json": {"schema": {"type": "object"}}}}}}
    },
    "/v1/health/ready": {
      "get": {"operationId": "getReady", "summary": "Readiness: the timeline as it stood at start is applied and the timeline can be written.",
              "description": "503 with a reason (replaying the timeline, timeline unavailable, stopping) otherwise.",
              "security": [{}],
              "responses": {"200": {"description": "OK", "content": {"application/json": {"schema": {"type": "object"}}}},
                            "503": {"description": "Not ready", "content": {"application/json": {"schema": {"type": "object"}}}}}}
    },
    "/v1/health/live": {
      "get": {"operationId": "getLive", "summary": "Liveness: the process answers (200 even while the timeline's database is away).",
              "security": [{}],
              "responses": {"200": {"description": "OK", "content": {"application/json": {"schema": {"type": "object"}}}}}}
    },
    "/v1/metrics": {
      "get": {"operationId": "getMetrics", "summary": "Prometheus text: requests by route and status, latency histograms, DCP runs, coalesced changes, rays, timeline length, sessions, streams, frames rendered and their render time, snapshot materialisations and cache hits.",
              "security": [{}],
              "responses": {"200": {"description": "OK", "content": {"text/plain": {"schema": {"type": "string"}}}}}}
    },
    "/v1/openapi.json": {
      "get": {"operationId": "getOpenApi", "summary": "This document.",
              "security": [{}],
              "responses": {"200": {"description": "OK", "content": {"application/json": {"schema": {"type": "object"}}}}}}
    },
    "/v1/scene": {
      "get": {"operationId": "getScene", "summary": "The room: name, hash, capture region, cameras, the ILF's layout and light models, the captured light state, what frames render (cameras, default camera, objects, limits) and the scene file.",
              "security": [{}],
              "responses": {"200": {"description": "OK", "content": {"application/json": {"schema": {"type": "object"}}}}}}
    },
    "/v1/lights": {
      "get": {"operationId": "listLights", "summary": "Every light's full state at the timeline's end, with the last event id.",
              "security": [{}],
              "responses": {"200": {"description": "OK", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/LightState"}}}}}},
      "post": {"operationId": "addLight", "summary": "Add a light to the timeline (an event {\"add\": light}); durable before the answer.",
               "security": [{"bearerAuth": []}],
               "parameters": [{"$ref": "#/components/parameters/IdempotencyKey"}],
               "requestBody": {"required": true, "content": {"application/json": {"schema": {"$ref": "#/components/schemas/LightDefinition"}}}},
               "responses": {"201": {"description": "Added: the event id, the snapshot version that will include it, and the light's id (Location: /v1/lights/{id}).",
                                     "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Accepted"}}}},
                             "409": {"$ref": "#/components/responses/Conflict"},
                             "422": {"$ref": "#/components/responses/KeyReused"},
                             "429": {"$ref": "#/components/responses/TooManyLights"}}}
    },
    "/v1/lights/{id}": {
      "get": {"operationId": "getLight", "summary": "One light's state now and at capture, and its model (type, geometry, emission).",
              "security": [{}],
              "parameters": [{"$ref": "#/components/parameters/id"}],
              "responses": {"200": {"description": "OK", "content": {"application/json": {"schema": {"type": "object"}}}},
                            "404": {"$ref": "#/components/responses/NotFound"}}},
      "delete": {"operationId": "removeLight", "summary": "Remove a light from the timeline (an event {\"remove\": id}); durable before the answer.",
                 "security": [{"bearerAuth": []}],
                 "parameters": [{"$ref": "#/components/parameters/id"},
                                {"name": "t", "in": "query", "schema": {"type": "number", "minimum": 0, "maximum": 9.2e9}, "description": "When it takes effect (s), as a change's t; default now."}],
                 "responses": {"202": {"description": "Accepted: the event id and the snapshot version that will include it.",
                                       "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Accepted"}}}},
                               "404": {"$ref": "#/components/responses/NotFound"},
                               "409": {"$ref": "#/components/responses/Conflict"}}}
    },
    "/v1/changes": {
      "post": {"operationId": "postChange", "summary": "Append a light change (one or many lights) to the timeline; durable before the answer.",
               "security": [{"bearerAuth": []}],
               "parameters": [{"$ref": "#/components/parameters/IdempotencyKey"}],
               "requestBody": {"required": true, "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Change"}}}},
               "responses": {"200": {"description": "The change changes nothing: no event, the current version.",
                                     "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Accepted"}}}},
                             "202": {"description": "Accepted: the event id and the snapshot version that will include it.",
                                     "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Accepted"}}}},
                             "409": {"$ref": "#/components/responses/Conflict"},
                             "422": {"$ref": "#/components/responses/KeyReused"}}}
    },
    "/v1/timeline": {
      "get": {"operationId": "getTimeline", "summary": "Events by time (from/to, s) or by id (after), with their snapshot versions.",
              "security": [{}],
              "parameters": [
                {"name": "from", "in": "query", "schema": {"type": "number"}},
                {"name": "to", "in": "query", "schema": {"type": "number"}},
                {"name": "after", "in": "query", "schema": {"type": "integer"}, "description": "Events with a larger id, in id order"},
                {"name": "limit", "in": "query", "schema": {"type": "integer", "default": 1000, "minimum": 1, "maximum": 10000}}],
              "responses": {"200": {"description": "OK", "content": {"application/json": {"schema": {"type": "object",
                              "properties": {"events": {"type": "array", "items": {"$ref": "#/components/schemas/TimelineEvent"}},
                                             "truncated": {"type": "boolean"}, "last_id": {"type": "integer"},
                                             "applied_version": {"type": "integer"}}}}}}}}
    },
    "/v1/timeline/stream": {
      "get": {"operationId": "streamTimeline", "summary": "Server-Sent Events: 'change' events with id: (Last-Event-ID or ?after= resumes) and 'snapshot' notices {version, t} without id.",
              "security": [{}],
              "parameters": [
                {"name": "Last-Event-ID", "in": "header", "schema": {"type": "integer"}},
                {"name": "after", "in": "query", "schema": {"type": "integer"}}],
              "responses": {"200": {"description": "An event stream", "content": {"text/event-stream": {"schema": {"type": "string"}}}}}}
    },
    "/v1/frames": {
      "get": {"operationId": "getFrame", "summary": "A frame at time t: the synthetic objects (tilf serve --objects; without it the room alone) rendered from a named camera, lit by the latest snapshot at or before t. Deterministic: one version, camera, size and spp give the same pixels.",
              "description": "Needs the token with --protect-reads. HEAD answers the headers without rendering. The render stops when the client disconnects.",
              "security": [{}, {"bearerAuth": []}],
              "parameters": [
                {"$ref": "#/components/parameters/t"},
                {"$ref": "#/components/parameters/camera"},
                {"$ref": "#/components/parameters/eye"},
                {"$ref": "#/components/parameters/target"},
                {"$ref": "#/components/parameters/fov"},
                {"$ref": "#/components/parameters/width"},
                {"$ref": "#/components/parameters/height"},
                {"name": "spp", "in": "query", "schema": {"type": "integer", "minimum": 1, "default": 1}, "description": "Samples per pixel, at most --max-spp (default 64)"},
                {"name": "format", "in": "query", "schema": {"type": "string", "enum": ["png", "exr"], "default": "png"}, "description": "png: 8-bit sRGB, tone-mapped; exr: linear float RGB"},
                {"name": "layers", "in": "query", "schema": {"type": "string", "enum": ["composite"]}, "description": "With format=exr: a multichannel EXR of the compositing layers (docs/rendering.md): R, G, B, A (the objects premultiplied, their alpha), matte.*, direct.*, indirect.*, difference.*, frame.*"},
                {"$ref": "#/components/parameters/exposure"}],
              "responses": {"200": {"description": "The frame; X-Tilf-Version and X-Tilf-Time name the snapshot, X-Tilf-Camera the camera.",
                                    "content": {"image/png": {"schema": {"type": "string", "format": "binary"}},
                                                "image/x-exr": {"schema": {"type": "string", "format": "binary"}}}}}}
    },
    "/v1/frames/stream": {
      "get": {"operationId": "streamFrame", "summary": "One frame refined while the client watches: multipart/x-mixed-replace, one image per pass (samples 1, 2, 4 … up to spp), each part with X-Tilf-Version, X-Tilf-Time and X-Tilf-Samples. Restarts from one sample when the snapshot it shows changes; ends once refined when t is given and no later event can change it, else stays open until the client leaves.",
              "description": "Needs the token with --protect-reads. Each pass holds one render slot; a stream counts against --max-streams. A new view is a new request.",
              "security": [{}, {"bearerAuth": []}],
              "parameters": [
                {"$ref": "#/components/parameters/t"},
                {"$ref": "#/components/parameters/camera"},
                {"$ref": "#/components/parameters/eye"},
                {"$ref": "#/components/parameters/target"},
                {"$ref": "#/components/parameters/fov"},
                {"$ref": "#/components/parameters/width"},
                {"$ref": "#/components/parameters/height"},
                {"name": "spp", "in": "query", "schema": {"type": "integer", "minimum": 1}, "description": "Samples per pixel to refine to, at most --max-spp (the default)"},
                {"name": "format", "in": "query", "schema": {"type": "string", "enum": ["jpeg", "png"], "default": "jpeg"}},
                {"$ref": "#/components/parameters/exposure"}],
              "responses": {"200": {"description": "The refinements, each part an image.",
                                    "content": {"multipart/x-mixed-replace": {"schema": {"type": "string", "format": "binary"}}}}}}
    },
    "/v1/ilf/slice": {
      "get": {"operationId": "getSlice", "summary": "An ILF slice at time t: a lat-long probe at a point, or one face's cells for one direction.",
              "description": "Needs the token with --protect-reads. HEAD answers the headers without rendering. Slices share the frames' bounded render pool.",
              "security": [{}, {"bearerAuth": []}],
              "parameters": [
                {"$ref": "#/components/parameters/t"},
                {"name": "at", "in": "query", "schema": {"type": "string"}, "description": "x,y,z inside the capture region (|v| <= 1e6)"},
                {"name": "res", "in": "query", "schema": {"type": "string", "default": "128x64"}, "description": "WxH of an at= slice, at most --max-slice-pixels"},
                {"name": "face", "in": "query", "schema": {"type": "string", "enum": ["-x", "+x", "-y", "+y", "-z", "+z"]}},
                {"name": "dir", "in": "query", "schema": {"type": "string", "default": "0,0"}, "description": "theta,phi in degrees for face= (theta in [0, 90], |phi| <= 360)"},
                {"name": "format", "in": "query", "schema": {"type": "string", "enum": ["png", "exr"], "default": "png"}},
                {"name": "exposure", "in": "query", "schema": {"type": "number", "default": 0, "minimum": -64, "maximum": 64}, "description": "PNG exposure in stops"}],
              "responses": {"200": {"description": "The image; X-Tilf-Version and X-Tilf-Time name the snapshot.",
                                    "content": {"image/png": {"schema": {"type": "string", "format": "binary"}},
                                                "image/x-exr": {"schema": {"type": "string", "format": "binary"}}}}}}
    },
    "/v1/sessions": {
      "post": {"operationId": "createSession", "summary": "Start a live tracking session; its changes enter the timeline as source session/<id>. Replicas on one PostgreSQL timeline: this replica runs it (within its --max-sessions); if it dies, another one takes it over where it stopped.",
               "security": [{"bearerAuth": []}],
               "requestBody": {"required": true, "content": {"application/json": {"schema": {"$ref": "#/components/schemas/SessionRequest"}}}},
               "responses": {"201": {"description": "Started", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Session"}}}},
                             "429": {"$ref": "#/components/responses/TooManySessions"}}},
      "get": {"operationId": "listSessions", "summary": "Running and recently ended sessions (replicas on one PostgreSQL timeline: every replica's; max_running is this replica's limit).",
              "security": [{}],
              "responses": {"200": {"description": "OK", "content": {"application/json": {"schema": {"type": "object",
                              "properties": {"sessions": {"type": "array", "items": {"$ref": "#/components/schemas/Session"}},
                                             "max_running": {"type": "integer"}}}}}}}}
    },
    "/v1/sessions/{id}": {
      "get": {"operationId": "getSession", "summary": "One session.",
              "security": [{}],
              "parameters": [{"$ref": "#/components/parameters/id"}],
              "responses": {"200": {"description": "OK", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Session"}}}},
                            "404": {"$ref": "#/components/responses/NotFound"}}},
      "delete": {"operationId": "deleteSession", "summary": "Stop a session (its changes so far stay on the timeline). Replicas on one PostgreSQL timeline: any replica stops any session; the answer waits, a few seconds at most, for the replica running it to stop it; while the database is away the stop is refused (503) and the session runs on.",
                 "security": [{"bearerAuth": []}],
                 "parameters": [{"$ref": "#/components/parameters/id"}],
                 "responses": {"200": {"description": "Stopped", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Session"}}}},
                               "404": {"$ref": "#/components/responses/NotFound"}}}
    }
  }
})json";

// The viewer's files (web_assets.hpp), as served.
void add_web_paths(nlohmann::json& doc) {
  int n = 0;
  for (const WebAsset& asset : web_assets()) {
    const std::string type(asset.content_type.substr(0, asset.content_type.find(';')));
    const bool page = asset.path == "/";
    doc["paths"][std::string(asset.path)]["get"] = {
        {"operationId", page ? "getViewer" : "getViewerFile" + std::to_string(++n)},
        {"summary", page ? "The viewer: a web page showing the current frame refined "
                           "progressively, a timeline scrubber, the lights' editor, tracking "
                           "sessions and ILF slices (docs/api.md, The viewer). It reads this API."
                         : "A file the viewer's page loads (server/web/)."},
        {"security", nlohmann::json::array({nlohmann::json::object()})},
        {"responses",
         {{"200",
           {{"description", "The file"},
            {"content", {{type, {{"schema", {{"type", "string"}}}}}}}}}}}};
  }
}

// The answers of the checks in front of every handler (docs/api.md, "Security"), by status.
void add_gate_responses(nlohmann::json& doc) {
  for (auto& [path, ops] : doc.at("paths").items()) {
    for (auto& [method, op] : ops.items()) {
      nlohmann::json& responses = op["responses"];
      const auto add = [&responses](const std::string& status, const std::string& name) {
        if (!responses.contains(status))
          responses[status] = {{"$ref", "#/components/responses/" + name}};
      };
      add("400", "BadRequest");  // framing errors reach every route
      add("403", "ForeignOrigin");
      add("408", "RequestTimeout");
      add("421", "Misdirected");
      add("431", "HeaderTooLarge");
      add("503", "Unavailable");
      if (method == "get") add("416", "MultiRange");
      if (method == "post") {
        add("411", "LengthRequired");
        add("413", "PayloadTooLarge");
        add("415", "UnsupportedMediaType");
      }
      for (const nlohmann::json& requirement : op.at("security")) {
        if (requirement.contains("bearerAuth")) add("401", "Unauthorized");
      }
    }
  }
}

}  // namespace

const nlohmann::json& openapi_document() {
  static const nlohmann::json doc = [] {
    nlohmann::json d = nlohmann::json::parse(kDocument);
    d["info"]["version"] = kTilfVersion;
    add_web_paths(d);
    add_gate_responses(d);
    return d;
  }();
  return doc;
}

}  // namespace tilf::server
