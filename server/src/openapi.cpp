// The OpenAPI 3 description of /v1 (served at /v1/openapi.json). tests/server/api_test.cpp
// checks that its paths and methods are exactly the server's routes.
#include <tilf/server/api_service.hpp>

#include "version.hpp"  // generated

namespace tilf::server {
namespace {

constexpr const char* kDocument = R"json({
  "openapi": "3.0.3",
  "info": {
    "title": "tilf",
    "description": "Temporal Incident Light Fields: light changes on a durable timeline, propagated into a captured ILF by DCP; snapshots at any time t. Times are seconds since the Unix epoch. Every error is {\"error\": {\"code\", \"message\", \"field\"}}.",
    "version": "0"
  },
  "servers": [{"url": "http://127.0.0.1:8080"}],
  "components": {
    "securitySchemes": {"bearer": {"type": "http", "scheme": "bearer"}},
    "parameters": {
      "t": {"name": "t", "in": "query", "schema": {"type": "number"},
            "description": "Time in seconds since the Unix epoch; default: the latest snapshot."}
    },
    "responses": {
      "Error": {"description": "Refused; see the error's code and field.",
                "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}}
    },
    "schemas": {
      "Error": {
        "type": "object", "required": ["error"],
        "properties": {"error": {"type": "object", "required": ["code", "message", "field"],
          "properties": {
            "code": {"type": "string", "enum": ["malformed_json", "invalid", "unknown_light", "conflict", "too_large", "not_found", "method_not_allowed", "payload_too_large", "unauthorized", "limit", "unavailable", "bad_request", "internal"]},
            "message": {"type": "string"},
            "field": {"type": "string", "nullable": true, "description": "JSON path, query parameter or header at fault"}}}}
      },
      "LightChange": {
        "type": "object", "required": ["id"], "additionalProperties": false,
        "properties": {
          "id": {"type": "string"},
          "position": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
          "direction": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
          "intensity": {"type": "number", "minimum": 0},
          "color": {"type": "array", "items": {"type": "number", "minimum": 0}, "minItems": 3, "maxItems": 3},
          "on": {"type": "boolean"}}
      },
      "LightState": {
        "type": "object", "required": ["lights"],
        "properties": {"lights": {"type": "array", "items": {"$ref": "#/components/schemas/LightChange"}}}
      },
      "Change": {
        "allOf": [{"$ref": "#/components/schemas/LightState"},
                  {"type": "object", "properties": {"t": {"type": "number", "description": "When it takes effect (s); default now. Never before the timeline's last event."}}}]
      },
      "Accepted": {
        "type": "object",
        "properties": {"event_id": {"type": "integer"}, "version": {"type": "integer"}, "t": {"type": "number"}}
      },
      "TimelineEvent": {
        "type": "object",
        "properties": {
          "id": {"type": "integer"}, "version": {"type": "integer"}, "t": {"type": "number"},
          "t_ns": {"type": "integer"}, "received": {"type": "number"}, "source": {"type": "string"},
          "state": {"$ref": "#/components/schemas/LightState"}, "applied": {"type": "boolean"}}
      },
      "SessionRequest": {
        "type": "object", "required": ["source", "config"], "additionalProperties": false,
        "properties": {
          "source": {"type": "string", "description": "v4l2:///dev/videoN?..., libcamera://ID, replay://clip.mkv?pace=realtime|asap"},
          "config": {"type": "object", "description": "Tracking config (docs/tracking.md)"},
          "max_frames": {"type": "integer", "minimum": 0},
          "exposure": {"type": "number", "exclusiveMinimum": true, "minimum": 0}}
      },
      "Session": {
        "type": "object",
        "properties": {
          "id": {"type": "string"}, "source": {"type": "string"},
          "state": {"type": "string", "enum": ["running", "finished", "stopped", "failed"]},
          "error": {"type": "string"}, "frames": {"type": "integer"}, "changes": {"type": "integer"},
          "rejected": {"type": "integer"}, "lost": {"type": "integer"}, "found": {"type": "integer"},
          "fps": {"type": "number"}, "started": {"type": "number"}, "ended": {"type": "number", "nullable": true},
          "lost_lights": {"type": "array", "items": {"type": "string"}}}
      }
    }
  },
  "paths": {
    "/v1/health": {
      "get": {"summary": "Liveness, version, timeline length and applied snapshot version.",
              "responses": {"200": {"description": "OK", "content": {"application/json": {"schema": {"type": "object"}}}}}}
    },
    "/v1/metrics": {
      "get": {"summary": "Prometheus text: requests by route and status, latency histograms, DCP runs, coalesced changes, rays, timeline length, sessions, streams, frames rendered and their render time, snapshot materialisations and cache hits.",
              "responses": {"200": {"description": "OK", "content": {"text/plain": {"schema": {"type": "string"}}}}}}
    },
    "/v1/openapi.json": {
      "get": {"summary": "This document.",
              "responses": {"200": {"description": "OK", "content": {"application/json": {"schema": {"type": "object"}}}}}}
    },
    "/v1/scene": {
      "get": {"summary": "The room: name, hash, capture region, cameras, the ILF's layout and light models, the captured light state, what frames render (cameras, default camera, objects, limits) and the scene file.",
              "responses": {"200": {"description": "OK", "content": {"application/json": {"schema": {"type": "object"}}}}}}
    },
    "/v1/lights": {
      "get": {"summary": "Every light's full state at the timeline's end, with the last event id.",
              "responses": {"200": {"description": "OK", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/LightState"}}}}}}
    },
    "/v1/lights/{id}": {
      "get": {"summary": "One light's state now and at capture.",
              "parameters": [{"name": "id", "in": "path", "required": true, "schema": {"type": "string"}}],
              "responses": {"200": {"description": "OK", "content": {"application/json": {"schema": {"type": "object"}}}},
                            "404": {"$ref": "#/components/responses/Error"}}}
    },
    "/v1/changes": {
      "post": {"summary": "Append a light change (one or many lights) to the timeline; durable before the answer.",
               "security": [{"bearer": []}],
               "requestBody": {"required": true, "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Change"}}}},
               "responses": {"202": {"description": "Accepted: the event id and the snapshot version that will include it.",
                                     "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Accepted"}}}},
                             "400": {"$ref": "#/components/responses/Error"},
                             "401": {"$ref": "#/components/responses/Error"},
                             "409": {"$ref": "#/components/responses/Error"},
                             "413": {"$ref": "#/components/responses/Error"}}}
    },
    "/v1/timeline": {
      "get": {"summary": "Events by time (from/to, s) or by id (after), with their snapshot versions.",
              "parameters": [
                {"name": "from", "in": "query", "schema": {"type": "number"}},
                {"name": "to", "in": "query", "schema": {"type": "number"}},
                {"name": "after", "in": "query", "schema": {"type": "integer"}, "description": "Events with a larger id, in id order"},
                {"name": "limit", "in": "query", "schema": {"type": "integer", "default": 1000}}],
              "responses": {"200": {"description": "OK", "content": {"application/json": {"schema": {"type": "object",
                              "properties": {"events": {"type": "array", "items": {"$ref": "#/components/schemas/TimelineEvent"}},
                                             "truncated": {"type": "boolean"}, "last_id": {"type": "integer"},
                                             "applied_version": {"type": "integer"}}}}}},
                            "400": {"$ref": "#/components/responses/Error"}}}
    },
    "/v1/timeline/stream": {
      "get": {"summary": "Server-Sent Events: 'change' events with id: (Last-Event-ID or ?after= resumes) and 'snapshot' notices {version, t} without id.",
              "parameters": [
                {"name": "Last-Event-ID", "in": "header", "schema": {"type": "integer"}},
                {"name": "after", "in": "query", "schema": {"type": "integer"}}],
              "responses": {"200": {"description": "An event stream", "content": {"text/event-stream": {"schema": {"type": "string"}}}},
                            "503": {"$ref": "#/components/responses/Error"}}}
    },
    "/v1/frames": {
      "get": {"summary": "A frame at time t: the synthetic objects (tilf serve --objects; without it the room alone) rendered from a named camera, lit by the latest snapshot at or before t. Deterministic: one version, camera, size and spp give the same pixels.",
              "parameters": [
                {"$ref": "#/components/parameters/t"},
                {"name": "camera", "in": "query", "schema": {"type": "string"}, "description": "A camera of the objects file or the room (GET /v1/scene: frames.cameras); default 'main', else the first"},
                {"name": "width", "in": "query", "schema": {"type": "integer", "minimum": 1, "default": 640}},
                {"name": "height", "in": "query", "schema": {"type": "integer", "minimum": 1, "default": 360}, "description": "width x height at most --max-frame-pixels (default 1920x1080)"},
                {"name": "spp", "in": "query", "schema": {"type": "integer", "minimum": 1, "default": 1}, "description": "Samples per pixel, at most --max-spp (default 64)"},
                {"name": "format", "in": "query", "schema": {"type": "string", "enum": ["png", "exr"], "default": "png"}, "description": "png: 8-bit sRGB, tone-mapped; exr: linear float RGB"},
                {"name": "exposure", "in": "query", "schema": {"type": "number", "default": 0}, "description": "PNG exposure in stops"}],
              "responses": {"200": {"description": "The frame; X-Tilf-Version and X-Tilf-Time name the snapshot, X-Tilf-Camera the camera.",
                                    "content": {"image/png": {}, "image/x-exr": {}}},
                            "400": {"$ref": "#/components/responses/Error"},
                            "503": {"$ref": "#/components/responses/Error"}}}
    },
    "/v1/ilf/slice": {
      "get": {"summary": "An ILF slice at time t: a lat-long probe at a point, or one face's cells for one direction.",
              "parameters": [
                {"$ref": "#/components/parameters/t"},
                {"name": "at", "in": "query", "schema": {"type": "string"}, "description": "x,y,z inside the capture region"},
                {"name": "res", "in": "query", "schema": {"type": "string", "default": "128x64"}, "description": "WxH of an at= slice"},
                {"name": "face", "in": "query", "schema": {"type": "string", "enum": ["-x", "+x", "-y", "+y", "-z", "+z"]}},
                {"name": "dir", "in": "query", "schema": {"type": "string", "default": "0,0"}, "description": "theta,phi in degrees for face="},
                {"name": "format", "in": "query", "schema": {"type": "string", "enum": ["png", "exr"], "default": "png"}},
                {"name": "exposure", "in": "query", "schema": {"type": "number", "default": 0}, "description": "PNG exposure in stops"}],
              "responses": {"200": {"description": "The image; X-Tilf-Version and X-Tilf-Time name the snapshot.",
                                    "content": {"image/png": {}, "image/x-exr": {}}},
                            "400": {"$ref": "#/components/responses/Error"}}}
    },
    "/v1/sessions": {
      "post": {"summary": "Start a live tracking session; its changes enter the timeline as source session/<id>.",
               "security": [{"bearer": []}],
               "requestBody": {"required": true, "content": {"application/json": {"schema": {"$ref": "#/components/schemas/SessionRequest"}}}},
               "responses": {"201": {"description": "Started", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Session"}}}},
                             "400": {"$ref": "#/components/responses/Error"},
                             "401": {"$ref": "#/components/responses/Error"},
                             "429": {"$ref": "#/components/responses/Error"}}},
      "get": {"summary": "Running and recently ended sessions.",
              "responses": {"200": {"description": "OK", "content": {"application/json": {"schema": {"type": "object",
                              "properties": {"sessions": {"type": "array", "items": {"$ref": "#/components/schemas/Session"}},
                                             "max_running": {"type": "integer"}}}}}}}}
    },
    "/v1/sessions/{id}": {
      "get": {"summary": "One session.",
              "parameters": [{"name": "id", "in": "path", "required": true, "schema": {"type": "string"}}],
              "responses": {"200": {"description": "OK", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Session"}}}},
                            "404": {"$ref": "#/components/responses/Error"}}},
      "delete": {"summary": "Stop a session (its changes so far stay on the timeline).",
                 "security": [{"bearer": []}],
                 "parameters": [{"name": "id", "in": "path", "required": true, "schema": {"type": "string"}}],
                 "responses": {"200": {"description": "Stopped", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Session"}}}},
                               "401": {"$ref": "#/components/responses/Error"},
                               "404": {"$ref": "#/components/responses/Error"}}}
    }
  }
})json";

}  // namespace

const nlohmann::json& openapi_document() {
  static const nlohmann::json doc = [] {
    nlohmann::json d = nlohmann::json::parse(kDocument);
    d["info"]["version"] = kTilfVersion;
    return d;
  }();
  return doc;
}

}  // namespace tilf::server
