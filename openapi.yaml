openapi: 3.1.0
info:
  title: handfit
  version: 1.0.0
  summary: Data-glove calibration and joint-angle estimation adapted to each user's hand size.
  description: |
    A 5-sensor data glove is turned into 15 finger joint angles with models built from
    base persons (people recorded once with a reference glove) and adapted to each
    user's hand size, estimated from one clenched fist.

    Conventions:
    - JSON everywhere; unknown fields in request bodies are refused (400), and so are
      unknown query parameters on every route: a route that lists no query parameter
      refuses any (400 `invalid_input`).
    - Sensor vectors are 5 numbers, thumb first; error details number sensors from 1
      (thumb) to 5. Raw values are the glove's 12-bit readings (0 to 4095); normalized
      values are MCP-equivalent degrees (eq 2.6 of the method), accepted from -180 to
      360, in a user's frames and in recordings and profiles alike.
    - Joint angles are 5 rows (thumb first) of `[j1, j2, j3]` = DIP, PIP, MCP (thumb:
      IP, MCP, CMC), degrees, -90 to 180 in recordings. Hand sizes are 10 to 30 cm.
    - No response holds `null` where a number belongs; optional fields are left out.
    - Errors are `application/problem+json` (RFC 9457) with a stable `code`.
    - Admin writes need `Authorization: Bearer <admin token>` (the `--admin-token`, or
      a stored client of scope `admin`). Client endpoints (reads of base persons,
      calibrations, estimation, streaming) need a client token when the server has
      some (`HANDFIT_CLIENT_TOKENS`, or stored clients with live tokens); an admin
      token is accepted there too. No token or a malformed `Authorization` header is
      401, a token that is unknown, revoked or not good for the route is 403.
    - A calibration belongs to the principal that created it. Another client gets 404
      for it on every route (get, list, estimate, enrollment, stream, tickets, delete),
      as if it did not exist; the admin sees every calibration.
    - Expensive work is limited per principal (in the open mode, a client without a
      token by its address): model fits (creating a calibration,
      enrolling trials, uploading or replacing a base person; 30 at once, then 1 per
      second, `--fit-rate`, `--fit-burst`) and frames estimated over REST (100,000 at
      once, then 10,000 per second, `--estimate-rate`, `--estimate-burst`). Past a limit
      the answer is 429 `rate_limited` with `Retry-After` in whole seconds. A stream may
      send 1000 messages per second after a burst of 1000 (`--ws-max-frame-rate`,
      `--ws-frame-burst`); past it, it is closed with 4029.
    - A new database starts with the synthetic base persons of `profiles/` (unless the
      server runs with `--no-default-profiles`). They are loaded only into a database
      that has never held a base person, so base persons an admin deleted, the bundled
      ones included, do not come back at the next start.
servers:
  - url: http://127.0.0.1:8080
tags:
  - name: base persons
  - name: calibrations
  - name: clients
  - name: streaming
  - name: operations
  - name: discovery
  - name: admin panel
components:
  securitySchemes:
    admin:
      type: http
      scheme: bearer
      description: The admin token (`--admin-token`, generated and logged at start when absent).
    client:
      type: http
      scheme: bearer
      description: A client token (`HANDFIT_CLIENT_TOKENS`, or one drawn by `POST /v1/clients`); not needed when none is configured or stored.
  parameters:
    Id:
      name: id
      in: path
      required: true
      schema: { type: string }
    IdempotencyKey:
      name: Idempotency-Key
      in: header
      required: false
      schema: { type: string, minLength: 1, maxLength: 255, pattern: '^[!-~]+$' }
      description: |
        Names this write so it can be retried safely (after a 503, a 408 or a dropped
        connection): a retry with the same key and the same request (method, path and
        body) gets the first answer again, marked `Idempotent-Replayed: true`, from any
        server and after a crash, and the write is done once. The same key with another
        request is 422. Keys are the caller's own (another principal's key of the same
        text is another key) and are kept `--idempotency-ttl` (24 hours by default).
        Use a new random key (a UUID) per write; 1 to 255 visible ASCII characters.
  responses:
    InvalidInput:
      description: '`invalid_input`: malformed or incomplete JSON, unknown fields or query parameters, values of the wrong shape or out of range, a non-WebSocket request to the stream.'
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/Problem' }
          example: { type: 'urn:handfit:problem:invalid_input', title: Invalid input, status: 400, detail: 'fist frame 0 (normalized), sensor 3 is 900, outside the allowed range -180 to 360', code: invalid_input }
    Unprocessable:
      description: '`unprocessable_input`: well-formed input whose data cannot be used: a measured `hand_size_cm` outside the human range (14.5 to 22.5 cm), an enrollment trial the calibration''s model cannot take (the detail names the trial''s index and motion), or an `Idempotency-Key` used before with another request.'
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/Problem' }
          example: { type: 'urn:handfit:problem:unprocessable_input', title: Unprocessable input, status: 422, detail: 'hand_size_cm (the measured hand length, wrist crease to the tip of the middle finger, cm) is 7, outside the allowed range [14.5, 22.5]', code: unprocessable_input }
    Unauthorized:
      description: '`unauthorized`: no token, or an `Authorization` header that is not `Bearer <token>`.'
      headers: { WWW-Authenticate: { schema: { type: string }, description: '`Bearer`' } }
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/Problem' }
          example: { type: 'urn:handfit:problem:unauthorized', title: Unauthorized, status: 401, detail: 'this endpoint needs the admin token: `Authorization: Bearer <token>`', code: unauthorized }
    Forbidden:
      description: '`forbidden`: a token that is not good for this route (not the admin token, not a client token), or a browser Origin not allowed.'
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/Problem' }
          example: { type: 'urn:handfit:problem:forbidden', title: Forbidden, status: 403, detail: the token is not the admin token, code: forbidden }
    NotFound:
      description: '`not_found`: no such id (or one the caller may not see: another client''s calibration).'
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/Problem' }
          example: { type: 'urn:handfit:problem:not_found', title: Not found, status: 404, detail: no calibration with id 7d0c..., code: not_found }
    Conflict:
      description: '`conflict` (a duplicate name or hand size, base persons that do not make a model) or `insufficient_base_persons` (fewer than 2).'
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/Problem' }
          examples:
            conflict:
              value: { type: 'urn:handfit:problem:conflict', title: Conflict, status: 409, detail: 'a base person named "Subject A" exists already', code: conflict }
            insufficient_base_persons:
              value: { type: 'urn:handfit:problem:insufficient_base_persons', title: Not enough base persons, status: 409, detail: 'a personalized calibration needs at least 2 base persons; the server has 1', code: insufficient_base_persons }
            insufficient_base_persons_for_the_hand_size_model:
              value: { type: 'urn:handfit:problem:insufficient_base_persons', title: Not enough base persons, status: 409, detail: "the hand-size model (eq 3.1: a line through the base persons' fist totals) needs at least 2 base persons; the server has 1", code: insufficient_base_persons }
    PayloadTooLarge:
      description: '`payload_too_large`: the body is over `--body-limit` (8 MiB by default).'
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/Problem' }
          example: { type: 'urn:handfit:problem:payload_too_large', title: Payload too large, status: 413, detail: the request body is larger than the limit of 8388608 bytes, code: payload_too_large }
    RequestTimeout:
      description: '`request_timeout`: the body did not arrive whole within `--body-read-timeout` (60 s by default), or, past its first 5 s, came slower than `--body-min-rate` (1024 bytes/s by default) on average. The connection is closed.'
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/Problem' }
          example: { type: 'urn:handfit:problem:request_timeout', title: Request timeout, status: 408, detail: the request body did not arrive within 1m, code: request_timeout }
    Busy:
      description: '`unavailable`, with `Retry-After` (seconds) saying when to try again: the request bodies held at once by the server, all requests together, would go past `--inflight-body-limit` (64 MiB by default; the connection is then closed), or the database cannot take the write now.'
      headers: { Retry-After: { schema: { type: integer }, description: Seconds to wait. } }
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/Problem' }
          example: { type: 'urn:handfit:problem:unavailable', title: Service unavailable, status: 503, detail: the server holds as many request bodies as it may at once; try again shortly, code: unavailable }
    UnsupportedMediaType:
      description: '`unsupported_media_type`: the body is not sent as `Content-Type: application/json`.'
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/Problem' }
          example: { type: 'urn:handfit:problem:unsupported_media_type', title: Unsupported media type, status: 415, detail: 'the request body must be JSON with `Content-Type: application/json`', code: unsupported_media_type }
    RateLimited:
      description: '`rate_limited`: the client has used up its allowance of model fits (`--fit-rate` per second after a burst of `--fit-burst`, 1 and 30 by default) or of frames estimated over REST (`--estimate-rate` after `--estimate-burst`, 10,000 and 100,000 by default). `Retry-After` says in whole seconds (at least 1) when the request would be let through. The retry of a write sent with an `Idempotency-Key` whose answer is stored takes no fit, so it is answered, not refused.'
      headers: { Retry-After: { schema: { type: integer, minimum: 1 }, description: Whole seconds to wait. } }
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/Problem' }
          example: { type: 'urn:handfit:problem:rate_limited', title: Too many requests, status: 429, detail: 'too many model fits from this client: at most 1 per second (burst 30); try again in 1 s', code: rate_limited }
    Unavailable:
      description: '`unavailable` (the database does not answer, the server is shutting down) or `too_many_sessions` (`--max-sessions` are live; `Retry-After` says when to try again).'
      content:
        application/problem+json:
          schema: { $ref: '#/components/schemas/Problem' }
          example: { type: 'urn:handfit:problem:too_many_sessions', title: Too many sessions, status: 503, detail: the server already has its maximum of 1024 streaming sessions, code: too_many_sessions }
  schemas:
    Client:
      type: object
      required: [id, name, scope, configured, tokens]
      properties:
        id: { type: string, description: 'A stored client''s id, or `config:<name>` for a principal of `--admin-token` / `--client-tokens`. The owner of the calibrations it creates.' }
        name: { type: string }
        scope: { type: string, enum: [admin, client] }
        configured: { type: boolean, description: 'True for a principal of the command line (not stored; its token is not listed and cannot be revoked here).' }
        created_at: { type: string }
        tokens:
          type: array
          items:
            type: object
            required: [id, created_at]
            properties:
              id: { type: string }
              created_at: { type: string }
              revoked_at: { type: string, description: Present once revoked. }
    DrawnToken:
      type: object
      required: [id, token, created_at]
      properties:
        id: { type: string, description: The token's id, to revoke it by. }
        token: { type: string, description: 'The token''s text: `Authorization: Bearer <token>`. Shown once.' }
        created_at: { type: string }
    AuditEntry:
      type: object
      required: [seq, at, action, outcome]
      properties:
        seq: { type: integer }
        at: { type: string, description: RFC 3339, UTC. }
        principal: { type: string, description: 'The principal''s id; absent for the open mode''s anonymous client.' }
        principal_name: { type: string }
        action: { type: string }
        object: { type: string }
        address: { type: string, description: The peer's IP address. }
        outcome: { type: string, description: '`ok`, or the problem code of a refusal.' }
        detail: { type: object }
    Erased:
      type: object
      required: [user, calibrations, sessions]
      properties:
        user: { type: string }
        calibrations: { type: array, items: { type: string }, description: The ids of the calibrations erased. }
        sessions: { type: integer, description: Session records erased. }
    Problem:
      type: object
      required: [type, title, status, detail, code]
      properties:
        type: { type: string, description: '`urn:handfit:problem:<code>`' }
        title: { type: string }
        status: { type: integer }
        detail: { type: string, description: What is wrong. For 5xx a generic sentence; the cause is in the server log. }
        code:
          type: string
          enum: [invalid_input, not_found, conflict, unauthorized, forbidden, payload_too_large, request_timeout, unsupported_media_type, method_not_allowed, insufficient_base_persons, too_many_sessions, unavailable, internal, estimation_failed, unprocessable_input, rate_limited]
          description: |
            Stable code and its status: `invalid_input` 400, `unauthorized` 401 (no or
            malformed token), `forbidden` 403 (wrong token, or an Origin not allowed),
            `not_found` 404, `method_not_allowed` 405, `request_timeout` 408 (a body
            not received within `--body-read-timeout` or slower than `--body-min-rate`),
            `conflict` 409 (duplicate name or hand size), `insufficient_base_persons` 409,
            `payload_too_large` 413 (default limit 8 MiB), `unsupported_media_type` 415,
            `too_many_sessions` 503,
            `unavailable` 503, `internal` 500, `unprocessable_input` 422 (well-formed
            data the server cannot use: a measured hand size outside the human range, an
            enrollment trial the model cannot take). `estimation_failed` appears only in
            WebSocket error frames (the estimator refused a frame).
    Name:
      type: string
      minLength: 1
      maxLength: 200
      # Not blank (some character that is not white space) and no control character,
      # as the server checks: Unicode White_Space and category Cc, spelled out.
      pattern: '^[^\u0000-\u001f\u007f-\u009f]*[^\u0000-\u0020\u007f-\u00a0\u1680\u2000-\u200a\u2028\u2029\u202f\u205f\u3000][^\u0000-\u001f\u007f-\u009f]*$'
      description: 1 to 200 characters, not blank, no control characters.
    NotBlank:
      type: string
      pattern: '[^\u0009-\u000d\u0020\u0085\u00a0\u1680\u2000-\u200a\u2028\u2029\u202f\u205f\u3000]'
      description: Any string with a character that is not white space.
    Sensors:
      type: array
      items: { type: number }
      minItems: 5
      maxItems: 5
      description: Five sensor values, thumb first.
    NormalizedSensors:
      type: array
      items: { type: number, minimum: -180, maximum: 360 }
      minItems: 5
      maxItems: 5
      description: Five normalized sensor values (MCP-equivalent degrees, eq 2.6), thumb first.
    RawSensors:
      type: array
      items: { type: number, minimum: 0, maximum: 4095 }
      minItems: 5
      maxItems: 5
      description: Five raw 12-bit glove readings, thumb first.
    UserSensors:
      type: array
      items: { type: number, minimum: -180, maximum: 4095 }
      minItems: 5
      maxItems: 5
      description: 'Five sensor values, thumb first: raw (0 to 4095) when the calibration has a normalization, else normalized (-180 to 360).'
    RecordedAngles:
      type: array
      minItems: 5
      maxItems: 5
      items: { type: array, items: { type: number, minimum: -90, maximum: 180 }, minItems: 3, maxItems: 3 }
      description: Five rows (thumb first) of `[j1, j2, j3]` degrees, -90 to 180.
    Angles:
      type: array
      minItems: 5
      maxItems: 5
      items: { type: array, items: { type: number }, minItems: 3, maxItems: 3 }
      description: Five rows (thumb first) of `[j1, j2, j3]` degrees.
    Covariance:
      type: array
      minItems: 5
      maxItems: 5
      items: { type: array, items: { type: number }, minItems: 5, maxItems: 5 }
    Recording:
      type: object
      additionalProperties: false
      required: [name, hand_size_cm, fist, motions]
      properties:
        name: { $ref: '#/components/schemas/Name' }
        hand_size_cm: { type: number, minimum: 10, maximum: 30 }
        fist: { type: array, minItems: 1, items: { $ref: '#/components/schemas/NormalizedSensors' }, description: Clenched-fist frames, normalized. }
        motions:
          type: object
          minProperties: 1
          propertyNames: { $ref: '#/components/schemas/Name' }
          description: Motion name (snake_case) to trials (at least 3), each a list of at least 4 time-aligned frames from the motion's start to its completion.
          additionalProperties:
            type: array
            minItems: 3
            items:
              type: array
              minItems: 4
              items:
                type: object
                additionalProperties: false
                required: [s, angles]
                properties:
                  s: { $ref: '#/components/schemas/NormalizedSensors' }
                  angles: { $ref: '#/components/schemas/RecordedAngles' }
        grasps:
          type: object
          description: 'Optional: the six basic grasps of the object-shape method (eqs 2.4-2.5), all six or none, each with the dimensions of the object grasped and its trials (same form as a motion''s). With them the fitted profile has `object_shape`.'
          propertyNames: { enum: [pinch_small, pinch_large, grip_small, grip_large, clamp_small, clamp_large] }
          additionalProperties:
            type: object
            additionalProperties: false
            required: [object, trials]
            properties:
              object: { $ref: '#/components/schemas/ObjectDims' }
              trials: { type: array, minItems: 3, items: { type: array, minItems: 4, items: { type: object, additionalProperties: false, required: [s, angles], properties: { s: { $ref: '#/components/schemas/NormalizedSensors' }, angles: { $ref: '#/components/schemas/RecordedAngles' } } } } }
    ObjectDims:
      type: object
      additionalProperties: false
      required: [grip_width, non_grip_width, grip_depth]
      description: A grasped box's dimensions, cm (METHOD.md section 3).
      properties:
        grip_width: { type: number, minimum: 0, maximum: 1000, description: Between the thumb and the four fingers. }
        non_grip_width: { type: number, minimum: 0, maximum: 1000, description: Along the line of the four MCP joints. }
        grip_depth: { type: number, minimum: 0, maximum: 1000, description: Facing the palm. }
    Smoothing:
      type: object
      additionalProperties: false
      required: [min_cutoff_hz, beta, speed_cutoff_hz]
      description: One Euro smoothing of the angles over time (METHOD.md eq 10.10); off unless given.
      properties:
        min_cutoff_hz: { type: number, minimum: 0.001, maximum: 1000 }
        beta: { type: number, minimum: 0, maximum: 1000 }
        speed_cutoff_hz: { type: number, minimum: 0.001, maximum: 1000 }
    Estimator:
      type: string
      enum: [likelihood, euclidean, correlation, object_shape, adaptive, blend]
      description: '`blend` (METHOD.md section 12: inverse-distance weights over every sample point, the frame rescaled to the model''s fist) needs a blend or enrolled calibration, whose own estimator it is; `likelihood` (eqs 2.14-2.16) and `euclidean` (eqs 2.7-2.13) blend the representative motions; `correlation` (eqs 2.1-2.3) and `object_shape` (eqs 2.4-2.5, needs `object`) are line methods without ratios; `adaptive` (METHOD.md section 10) needs an adaptive calibration. By default a calibration''s own: `blend` for a blend or enrolled one, `adaptive` for an adaptive one, else `likelihood`. An estimator the calibration has no model for is 409.'
    Cubic:
      type: object
      additionalProperties: false
      required: [coeffs, range]
      properties:
        coeffs: { type: array, items: { type: number }, minItems: 4, maxItems: 4, description: '`[E, F, G, H]` of eq 2.11/2.12.' }
        range: { type: array, items: { type: number }, minItems: 2, maxItems: 2, description: Sensor range fitted on; inputs are clamped to it. }
    MotionProfile:
      type: object
      additionalProperties: false
      required: [cubics, points, n_trials]
      properties:
        cubics:
          type: object
          additionalProperties: false
          required: [fingers]
          properties:
            fingers: { type: array, minItems: 5, maxItems: 5, items: { type: array, minItems: 2, maxItems: 2, items: { $ref: '#/components/schemas/Cubic' } }, description: 'Per finger: the PIP (j2) and MCP (j3) cubics; j1 = (2/3) j2.' }
        points:
          type: array
          minItems: 25
          maxItems: 25
          items:
            type: object
            additionalProperties: false
            required: [mean, cov]
            properties:
              mean: { $ref: '#/components/schemas/Sensors' }
              cov: { $ref: '#/components/schemas/Covariance' }
        n_trials: { type: integer, minimum: 2 }
    Profile:
      type: object
      additionalProperties: false
      description: A fitted base person (what `GET /v1/base-persons/{id}` returns as `profile`).
      required: [name, hand_size_cm, fist, fist_total, motions]
      properties:
        name: { type: string }
        hand_size_cm: { type: number }
        fist: { $ref: '#/components/schemas/Sensors' }
        fist_total: { type: number, description: Sum of the mean fist (eq 3.1). }
        motions: { type: object, additionalProperties: { $ref: '#/components/schemas/MotionProfile' } }
        object_shape: { type: object, description: 'The object-shape method''s lines (eq 2.4) of the six basic grasps, when the recording held them.' }
    ProfileInput:
      description: 'A fitted profile as uploaded: the shape of `Profile`, with the bounds the server checks that a schema can state (name, hand size, bands). Covariances must also be symmetric positive definite and cubic ranges ordered (400 otherwise).'
      type: object
      additionalProperties: false
      required: [name, hand_size_cm, fist, fist_total, motions]
      properties:
        name: { $ref: '#/components/schemas/Name' }
        hand_size_cm: { type: number, minimum: 10, maximum: 30 }
        fist: { $ref: '#/components/schemas/NormalizedSensors' }
        fist_total: { type: number, description: Sum of the mean fist (eq 3.1). }
        motions:
          type: object
          minProperties: 1
          propertyNames: { $ref: '#/components/schemas/NotBlank' }
          additionalProperties: { $ref: '#/components/schemas/MotionProfile' }
        object_shape: { type: object, description: 'Optional: `{"mcp": [5 lines], "grasps": [6 of {"dims", "pip": [5 lines]}]}`, a line being `{"slope", "intercept"}`.' }
    BasePersonBody:
      oneOf:
        - type: object
          additionalProperties: false
          required: [recording]
          properties: { recording: { $ref: '#/components/schemas/Recording' } }
        - type: object
          additionalProperties: false
          required: [profile]
          properties: { profile: { $ref: '#/components/schemas/ProfileInput' } }
    BasePerson:
      type: object
      required: [id, name, hand_size_cm, motions, created_at, updated_at, profile]
      properties:
        id: { type: string }
        name: { type: string }
        hand_size_cm: { type: number }
        motions: { type: array, items: { type: string } }
        created_at: { type: string, format: date-time }
        updated_at: { type: string, format: date-time }
        profile: { $ref: '#/components/schemas/Profile' }
        diagnostics: { type: object, description: Fit residuals per motion and cubic (only for profiles fitted by this server). }
    BasePersonSummary:
      type: object
      required: [id, name, hand_size_cm, motions, created_at]
      properties:
        id: { type: string }
        name: { type: string }
        hand_size_cm: { type: number }
        motions: { type: array, items: { type: string } }
        created_at: { type: string, format: date-time }
    Mode:
      description: '`"blend"` (default): the base persons blended for the user''s fist, hand size and, given normalization samples, open hand (the `blend` estimator by default); `"enrolled"`: a blend model with the user''s own trials enrolled (`POST /v1/calibrations` with `enrollment`, or any calibration after `POST /v1/calibrations/{id}/enrollment`); `"personalized"`: interpolated between the two base persons nearest in estimated hand size (eqs 3.1, 3.5-3.9, 3.17); `"adaptive"`: every base person weighted by hand size, with the user''s own fist and, given normalization samples, open hand (METHOD.md section 10; same request as personalized); `{"fixed": id}`: one base person unchanged.'
      oneOf:
        - { type: string, enum: [blend, personalized, adaptive, enrolled] }
        - { type: object, additionalProperties: false, required: [fixed], properties: { fixed: { type: string } } }
    Normalization:
      description: Raw-glove users. Either the coefficients `[N1, N2]` per sensor of eq 2.6, or raw values at MCP 0/30/60/90 degrees to fit them from.
      oneOf:
        - type: object
          additionalProperties: false
          required: [coefficients]
          properties: { coefficients: { type: array, minItems: 5, maxItems: 5, items: { type: array, items: { type: number }, minItems: 2, maxItems: 2 } } }
        - type: object
          additionalProperties: false
          required: [samples]
          properties:
            samples:
              type: object
              additionalProperties: false
              required: ['0', '30', '60', '90']
              properties:
                '0': { $ref: '#/components/schemas/RawSensors' }
                '30': { $ref: '#/components/schemas/RawSensors' }
                '60': { $ref: '#/components/schemas/RawSensors' }
                '90': { $ref: '#/components/schemas/RawSensors' }
    EnrollmentTrial:
      type: object
      additionalProperties: false
      required: [motion, frames]
      properties:
        motion: { type: string, description: 'One of the model''s representative motions (the keys of the calibration''s `model.motions`).' }
        frames: { type: array, minItems: 1, maxItems: 10000, items: { $ref: '#/components/schemas/UserSensors' }, description: 'One trial from open hand to the motion''s completion, in order: raw when the calibration has a normalization, else normalized. Fewer than the estimation layer''s minimum, or a trial that never closes the hand, is 422.' }
    Enrollment:
      type: object
      additionalProperties: false
      required: [trials]
      properties:
        trials: { type: array, minItems: 1, maxItems: 64, items: { $ref: '#/components/schemas/EnrollmentTrial' } }
    EnrolledCalibration:
      allOf:
        - { $ref: '#/components/schemas/Calibration' }
        - type: object
          required: [enrollment]
          properties:
            enrollment:
              type: object
              required: [trials]
              properties: { trials: { type: object, additionalProperties: { type: integer, minimum: 0 }, description: The user's trials each motion now holds. } }
    HandSize:
      type: object
      description: 'How the hand size was reached (absent in calibrations made before it was kept). The range is 14.5 to 22.5 cm (METHOD.md "Setting").'
      required: [cm, source, clamped]
      additionalProperties: false
      properties:
        cm: { type: number, minimum: 14.5, maximum: 22.5, description: The hand size used, cm. }
        source: { type: string, enum: [client, fist], description: '`client`: the request''s `hand_size_cm`; `fist`: estimated from the fist.' }
        clamped: { type: boolean, description: 'The fist''s estimate lay outside the human range and `cm` is the nearer end of it.' }
        fist_estimate_cm: { type: number, description: 'The fist''s own estimate before any clamping; absent without a hand-size model (a fixed calibration beside a single base person).' }
    Calibration:
      type: object
      required: [id, user, mode, hand_size_cm, base_persons, extrapolated, model, created_at]
      properties:
        owner: { type: string, description: 'The id of the principal that made it (a stored client''s id or `config:<name>`); absent for calibrations made in the open mode.' }
        id: { type: string }
        user: { type: string }
        mode: { $ref: '#/components/schemas/Mode' }
        hand_size_cm: { type: number, description: 'The hand size the model was made for: `hand_size.cm` when the calibration has it, else estimated from the fist (eq 3.1).' }
        hand_size: { $ref: '#/components/schemas/HandSize' }
        base_persons:
          type: array
          items:
            type: object
            required: [id, hand_size_cm, weight]
            properties: { id: { type: string }, hand_size_cm: { type: number }, weight: { type: number } }
        extrapolated: { type: boolean, description: The hand size lies outside the base persons' range. }
        model: { type: object, description: 'The generated user model (hand_size_cm, base_persons by index, extrapolated, motions); kept with the calibration so it outlives its base persons.' }
        normalization: { type: object, description: '`{"coefficients": [[N1, N2] x 5]}`; present when frames are raw.' }
        created_at: { type: string, format: date-time }
    Estimate:
      type: object
      required: [ratios]
      properties:
        angles: { $ref: '#/components/schemas/Angles', description: 'When `output` lists `"angles"` (the default). Always within each joint''s anatomical range (METHOD.md section 11).' }
        ratios: { type: object, additionalProperties: { type: number }, description: 'Share of each motion (eqs 2.8/2.9, 2.16 or 10.9); empty for the line methods (`correlation`, `object_shape`).' }
        openxr: { type: array, minItems: 26, maxItems: 26, items: { $ref: '#/components/schemas/Joint' }, description: 'When `output` lists it: the 26 joints in XR_EXT_hand_tracking order (palm, wrist, thumb metacarpal ... little tip).' }
        webxr: { type: array, minItems: 25, maxItems: 25, items: { $ref: '#/components/schemas/Joint' }, description: 'When `output` lists it: the 25 joints of WebXR hand input, in XRHand order (wrist, thumb-metacarpal ... pinky-finger-tip).' }
        unity: { type: array, minItems: 26, maxItems: 26, items: { $ref: '#/components/schemas/Joint' }, description: 'When `output` lists it: the 26 joints in Unity XR Hands XRHandJointID order from Wrist (Wrist, Palm, ThumbMetacarpal ... LittleTip), OpenXR''s axes (convert to Unity''s left-handed frame as docs/gloves.md shows).' }
        clamped: { type: array, items: { type: array, minItems: 2, maxItems: 2, items: { type: integer, minimum: 0 } }, description: 'Present when angles were clamped into their anatomical ranges: `[finger, joint]` pairs, finger 0 = thumb, joint 0 = DIP (thumb IP), 1 = PIP (thumb MCP), 2 = MCP (thumb CMC).' }
    Output:
      type: array
      minItems: 1
      uniqueItems: true
      items: { type: string, enum: [angles, openxr, webxr, unity] }
      description: 'What each answer carries: the angles and/or the hand''s joints in these layouts. Default `["angles"]`.'
    Hand:
      type: string
      enum: [left, right]
      description: 'The hand the joints are posed for; default `right`. Left is the mirror image of right.'
    Splay:
      type: array
      minItems: 5
      maxItems: 5
      items: { type: number, minimum: -90, maximum: 90 }
      description: 'Abduction per finger at the MCP (thumb: CMC), degrees, thumb first; sign as METHOD.md section 11 defines. Left out: the resting spread.'
    Joint:
      type: object
      required: [position, orientation, radius]
      additionalProperties: false
      properties:
        position: { type: array, minItems: 3, maxItems: 3, items: { type: number }, description: 'Metres, in the wrist''s frame (the wrist at the origin; OpenXR axes: +Y out of the back of the hand, +Z from the fingers toward the wrist).' }
        orientation: { type: array, minItems: 4, maxItems: 4, items: { type: number }, description: 'Unit quaternion `[x, y, z, w]`: the joint''s axes in the wrist frame, +Z along the bone away from the tip, +Y out of the back of the hand.' }
        radius: { type: number, description: Metres. }
paths:
  /healthz:
    get:
      tags: [operations]
      summary: Liveness.
      responses:
        '200': { description: Alive., content: { application/json: { example: { status: ok } } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
  /readyz:
    get:
      tags: [operations]
      summary: Readiness (the database answers).
      responses:
        '200': { description: Ready., content: { application/json: { example: { status: ready } } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /metrics:
    get:
      tags: [operations]
      summary: Prometheus metrics (OpenMetrics text).
      description: handfit_sessions_open, handfit_sessions_total, handfit_frames_estimated_total, handfit_estimate_latency_seconds (histogram), handfit_errors_total{code}, handfit_session_records_written_total, handfit_session_records_retried_total, handfit_session_records_dropped_total, handfit_session_records_unwritten_at_stop_total, handfit_session_records_pending, handfit_request_body_bytes_held, handfit_tls_reloads_total{trigger}, handfit_tls_reload_failures_total{trigger}, process_resident_memory_bytes.
      responses:
        '200': { description: Metrics., content: { application/openmetrics-text: { schema: { type: string } } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
  /v1/base-persons:
    get:
      tags: [base persons]
      summary: List base persons (summaries, by hand size).
      security: [{ client: [] }, {}]
      responses:
        '200':
          description: Summaries.
          content: { application/json: { schema: { type: object, properties: { base_persons: { type: array, items: { $ref: '#/components/schemas/BasePersonSummary' } } } } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
    post:
      tags: [base persons]
      summary: Store a base person, fitted here from a recording or uploaded as a fitted profile.
      description: Names must be unique and hand sizes at least 0.05 cm apart (409 `conflict`). Stored whole or not at all.
      security: [{ admin: [] }]
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: '#/components/schemas/BasePersonBody' }
            examples:
              recording:
                summary: A (very short) recording of two motions, three trials each.
                value:
                  recording:
                    name: Subject A
                    hand_size_cm: 21.0
                    fist:
                      - [170, 175, 180, 185, 190]
                      - [172, 176, 181, 186, 189]
                    motions:
                      standard:
                        - - {"s": [0.0, 0.0, 0.0, 0.0, 0.0], "angles": [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]}
                          - {"s": [26.7, 34.8, 43.0, 51.2, 59.3], "angles": [[16.0, 24.0, 21.4], [20.9, 31.3, 27.8], [25.8, 38.7, 34.4], [30.7, 46.1, 41.0], [35.6, 53.4, 47.4]]}
                          - {"s": [53.3, 66.7, 80.0, 93.3, 106.7], "angles": [[32.0, 48.0, 42.6], [40.0, 60.0, 53.4], [48.0, 72.0, 64.0], [56.0, 84.0, 74.6], [64.0, 96.0, 85.4]]}
                          - {"s": [80.0, 101.5, 123.0, 144.5, 166.0], "angles": [[48.0, 72.0, 64.0], [60.9, 91.4, 81.2], [73.8, 110.7, 98.4], [86.7, 130.1, 115.6], [99.6, 149.4, 132.8]]}
                        - - {"s": [2.0, 2.0, 2.0, 2.0, 2.0], "angles": [[1.2, 1.8, 1.6], [1.2, 1.8, 1.6], [1.2, 1.8, 1.6], [1.2, 1.8, 1.6], [1.2, 1.8, 1.6]]}
                          - {"s": [28.7, 36.8, 45.0, 53.2, 61.3], "angles": [[17.2, 25.8, 23.0], [22.1, 33.1, 29.4], [27.0, 40.5, 36.0], [31.9, 47.9, 42.6], [36.8, 55.2, 49.0]]}
                          - {"s": [55.3, 68.7, 82.0, 95.3, 108.7], "angles": [[33.2, 49.8, 44.2], [41.2, 61.8, 55.0], [49.2, 73.8, 65.6], [57.2, 85.8, 76.2], [65.2, 97.8, 87.0]]}
                          - {"s": [82.0, 103.5, 125.0, 146.5, 168.0], "angles": [[49.2, 73.8, 65.6], [62.1, 93.2, 82.8], [75.0, 112.5, 100.0], [87.9, 131.8, 117.2], [100.8, 151.2, 134.4]]}
                        - - {"s": [4.0, 4.0, 4.0, 4.0, 4.0], "angles": [[2.4, 3.6, 3.2], [2.4, 3.6, 3.2], [2.4, 3.6, 3.2], [2.4, 3.6, 3.2], [2.4, 3.6, 3.2]]}
                          - {"s": [30.7, 38.8, 47.0, 55.2, 63.3], "angles": [[18.4, 27.6, 24.6], [23.3, 34.9, 31.0], [28.2, 42.3, 37.6], [33.1, 49.7, 44.2], [38.0, 57.0, 50.6]]}
                          - {"s": [57.3, 70.7, 84.0, 97.3, 110.7], "angles": [[34.4, 51.6, 45.8], [42.4, 63.6, 56.6], [50.4, 75.6, 67.2], [58.4, 87.6, 77.8], [66.4, 99.6, 88.6]]}
                          - {"s": [84.0, 105.5, 127.0, 148.5, 170.0], "angles": [[50.4, 75.6, 67.2], [63.3, 95.0, 84.4], [76.2, 114.3, 101.6], [89.1, 133.7, 118.8], [102.0, 153.0, 136.0]]}
                      tripod:
                        - - {"s": [0.0, 0.0, 0.0, 0.0, 0.0], "angles": [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]}
                          - {"s": [16.0, 21.5, 27.0, 32.5, 38.0], "angles": [[9.6, 14.4, 12.8], [12.9, 19.4, 17.2], [16.2, 24.3, 21.6], [19.5, 29.2, 26.0], [22.8, 34.2, 30.4]]}
                          - {"s": [32.0, 40.0, 48.0, 56.0, 64.0], "angles": [[19.2, 28.8, 25.6], [24.0, 36.0, 32.0], [28.8, 43.2, 38.4], [33.6, 50.4, 44.8], [38.4, 57.6, 51.2]]}
                          - {"s": [48.0, 61.5, 75.0, 88.5, 102.0], "angles": [[28.8, 43.2, 38.4], [36.9, 55.4, 49.2], [45.0, 67.5, 60.0], [53.1, 79.7, 70.8], [61.2, 91.8, 81.6]]}
                        - - {"s": [2.0, 2.0, 2.0, 2.0, 2.0], "angles": [[1.2, 1.8, 1.6], [1.2, 1.8, 1.6], [1.2, 1.8, 1.6], [1.2, 1.8, 1.6], [1.2, 1.8, 1.6]]}
                          - {"s": [18.0, 23.5, 29.0, 34.5, 40.0], "angles": [[10.8, 16.2, 14.4], [14.1, 21.2, 18.8], [17.4, 26.1, 23.2], [20.7, 31.1, 27.6], [24.0, 36.0, 32.0]]}
                          - {"s": [34.0, 42.0, 50.0, 58.0, 66.0], "angles": [[20.4, 30.6, 27.2], [25.2, 37.8, 33.6], [30.0, 45.0, 40.0], [34.8, 52.2, 46.4], [39.6, 59.4, 52.8]]}
                          - {"s": [50.0, 63.5, 77.0, 90.5, 104.0], "angles": [[30.0, 45.0, 40.0], [38.1, 57.1, 50.8], [46.2, 69.3, 61.6], [54.3, 81.5, 72.4], [62.4, 93.6, 83.2]]}
                        - - {"s": [4.0, 4.0, 4.0, 4.0, 4.0], "angles": [[2.4, 3.6, 3.2], [2.4, 3.6, 3.2], [2.4, 3.6, 3.2], [2.4, 3.6, 3.2], [2.4, 3.6, 3.2]]}
                          - {"s": [20.0, 25.5, 31.0, 36.5, 42.0], "angles": [[12.0, 18.0, 16.0], [15.3, 22.9, 20.4], [18.6, 27.9, 24.8], [21.9, 32.9, 29.2], [25.2, 37.8, 33.6]]}
                          - {"s": [36.0, 44.0, 52.0, 60.0, 68.0], "angles": [[21.6, 32.4, 28.8], [26.4, 39.6, 35.2], [31.2, 46.8, 41.6], [36.0, 54.0, 48.0], [40.8, 61.2, 54.4]]}
                          - {"s": [52.0, 65.5, 79.0, 92.5, 106.0], "angles": [[31.2, 46.8, 41.6], [39.3, 59.0, 52.4], [47.4, 71.1, 63.2], [55.5, 83.2, 74.0], [63.6, 95.4, 84.8]]}
      parameters: [{ $ref: '#/components/parameters/IdempotencyKey' }]
      responses:
        '201':
          description: Stored; `Location` names it.
          headers: { Location: { schema: { type: string }, description: '/v1/base-persons/{id}' } }
          content: { application/json: { schema: { $ref: '#/components/schemas/BasePerson' } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '409': { $ref: '#/components/responses/Conflict' }
        '408': { $ref: '#/components/responses/RequestTimeout' }
        '413': { $ref: '#/components/responses/PayloadTooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMediaType' }
        '429': { $ref: '#/components/responses/RateLimited' }
        '503': { $ref: '#/components/responses/Busy' }
        '422': { $ref: '#/components/responses/Unprocessable' }
  /v1/base-persons/{id}:
    parameters: [{ $ref: '#/components/parameters/Id' }]
    get:
      tags: [base persons]
      summary: One base person with its full profile.
      security: [{ client: [] }, {}]
      responses:
        '200': { description: The base person., content: { application/json: { schema: { $ref: '#/components/schemas/BasePerson' } } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
    put:
      tags: [base persons]
      summary: Replace a base person (same bodies as POST). Calibrations made earlier keep their own models.
      security: [{ admin: [] }]
      requestBody:
        required: true
        content: { application/json: { schema: { $ref: '#/components/schemas/BasePersonBody' } } }
      parameters: [{ $ref: '#/components/parameters/IdempotencyKey' }]
      responses:
        '200': { description: Replaced., content: { application/json: { schema: { $ref: '#/components/schemas/BasePerson' } } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
        '409': { $ref: '#/components/responses/Conflict' }
        '408': { $ref: '#/components/responses/RequestTimeout' }
        '413': { $ref: '#/components/responses/PayloadTooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMediaType' }
        '429': { $ref: '#/components/responses/RateLimited' }
        '503': { $ref: '#/components/responses/Busy' }
        '422': { $ref: '#/components/responses/Unprocessable' }
    patch:
      tags: [base persons]
      summary: Rename a base person; its profile's numbers and fit diagnostics stay as they are.
      security: [{ admin: [] }]
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: object
              additionalProperties: false
              required: [name]
              properties:
                name: { $ref: '#/components/schemas/Name' }
            example: { name: Subject A (2026) }
      responses:
        '200': { description: Renamed., content: { application/json: { schema: { $ref: '#/components/schemas/BasePerson' } } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
        '409': { $ref: '#/components/responses/Conflict' }
        '408': { $ref: '#/components/responses/RequestTimeout' }
        '413': { $ref: '#/components/responses/PayloadTooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMediaType' }
        '503': { $ref: '#/components/responses/Busy' }
    delete:
      tags: [base persons]
      summary: Delete a base person. Calibrations made from it keep working.
      security: [{ admin: [] }]
      responses:
        '204': { description: Deleted. }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
  /v1/base-persons/{a}/covariance-test/{b}:
    parameters:
      - { name: a, in: path, required: true, schema: { type: string } }
      - { name: b, in: path, required: true, schema: { type: string } }
    get:
      tags: [base persons]
      summary: "Box's M test (eqs 3.13-3.16) of equal covariances, per motion and time point."
      security: [{ client: [] }, {}]
      parameters:
        - { name: alpha, in: query, required: false, schema: { type: number, default: 0.001, exclusiveMinimum: 0, exclusiveMaximum: 1 }, example: 0.001 }
      responses:
        '200':
          description: 'Per motion: the points (m, b, chi2, df, p_value), how many are rejected at alpha, and `equal`.'
          content: { application/json: { schema: { type: object, required: [a, b, alpha, critical_value, motions] } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
  /v1/hand-size-model:
    get:
      tags: [base persons]
      summary: The hand-size regression h = a S_total + b (eq 3.1) over the current base persons.
      description: Needs at least 2 base persons (409 `insufficient_base_persons`) whose fist totals are not all equal (409 `conflict`).
      security: [{ client: [] }, {}]
      responses:
        '200':
          description: Coefficients, fit and points.
          content: { application/json: { example: { a: 0.1, b: 3.2, r2: 0.97, points: [{ id: '7d0c...', name: Subject A, fist_total: 700.0, hand_size_cm: 17.0 }] } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '409': { $ref: '#/components/responses/Conflict' }
  /v1/calibrations:
    get:
      tags: [calibrations]
      summary: List calibrations, newest first (without their models).
      security: [{ client: [] }, {}]
      parameters:
        - { name: user, in: query, required: false, schema: { type: string } }
        - { name: limit, in: query, required: false, schema: { type: integer, minimum: 1, maximum: 1000, default: 100 } }
      responses:
        '200': { description: Summaries (id, user, mode, hand_size_cm, extrapolated, raw_frames, created_at)., content: { application/json: { schema: { type: object, properties: { calibrations: { type: array } } } } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
    post:
      tags: [calibrations]
      summary: Calibrate a user from a clenched fist.
      description: |
        Fist frames are raw when `normalization` is given (and every later frame of this
        calibration is raw too, normalized by the server), else normalized. Every mode made
        from base persons' interpolation or mix needs at least two base persons (409
        `insufficient_base_persons`). Without `mode` the calibration is `blend`.
      security: [{ client: [] }, {}]
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: object
              additionalProperties: false
              required: [user, fist]
              properties:
                user: { $ref: '#/components/schemas/Name' }
                fist: { type: array, minItems: 1, maxItems: 10000, items: { $ref: '#/components/schemas/UserSensors' }, description: 'Raw (0 to 4095) when `normalization` is given, else normalized (-180 to 360).' }
                normalization: { oneOf: [{ $ref: '#/components/schemas/Normalization' }, { type: 'null' }], description: '`null` is the same as leaving it out: the fist and every later frame are normalized.' }
                mode: { $ref: '#/components/schemas/Mode' }
                enrollment: { oneOf: [{ $ref: '#/components/schemas/Enrollment' }, { type: 'null' }], description: 'With `"mode": "enrolled"` only (and needed by it): the user''s own trials, enrolled into the blend model before it is stored. Frames raw when `normalization` is given, else normalized, like the fist. `null` is the same as leaving it out.' }
                hand_size_cm: { oneOf: [{ type: number, minimum: 14.5, maximum: 22.5 }, { type: 'null' }], description: 'The user''s measured hand length, wrist crease to the tip of the middle finger, cm: the model is made for it instead of the fist''s estimate. Outside 14.5 to 22.5 cm it is refused (422 `unprocessable_input`). `null` is the same as leaving it out.' }
                owner: { oneOf: [{ type: string }, { type: 'null' }], description: 'The client the calibration is made for, by its id in `GET /v1/clients` (a stored client or `config:<name>`): it is then that client''s to see and stream, as if the client had made it. The admin only (a client may name itself; another owner is 403 `forbidden`); an id that is no client, or a deleted one, is 400 `invalid_input`. Absent or `null`: the caller''s own.' }
            examples:
              for_a_client:
                summary: Made by the admin for a stored client (a headset), whose calibration it is.
                value: { user: subject-7, fist: [[140.0, 145.0, 150.0, 155.0, 160.0]], owner: CLIENT_ID }
              personalized:
                summary: Normalized frames, personalized model.
                value: { user: subject-4, fist: [[140.0, 145.0, 150.0, 155.0, 160.0], [141.0, 146.5, 150.5, 154.0, 161.0]], mode: personalized }
              measured_hand_size:
                summary: Normalized frames and the user's measured hand length.
                value: { user: subject-4, fist: [[140.0, 145.0, 150.0, 155.0, 160.0]], hand_size_cm: 17.6 }
              raw_with_samples:
                summary: Raw frames; the server fits the normalization from 0/30/60/90 degree samples.
                value:
                  user: subject-5
                  fist: [[2700, 2760, 2830, 2900, 2960]]
                  normalization: { samples: { '0': [800, 800, 800, 800, 800], '30': [1200, 1200, 1200, 1200, 1200], '60': [1600, 1600, 1600, 1600, 1600], '90': [2000, 2000, 2000, 2000, 2000] } }
                  mode: personalized
              adaptive:
                summary: The same request, the adaptive mode (METHOD.md section 10).
                value:
                  user: subject-5
                  fist: [[2700, 2760, 2830, 2900, 2960]]
                  normalization: { samples: { '0': [800, 800, 800, 800, 800], '30': [1200, 1200, 1200, 1200, 1200], '60': [1600, 1600, 1600, 1600, 1600], '90': [2000, 2000, 2000, 2000, 2000] } }
                  mode: adaptive
              fixed_with_coefficients:
                summary: Raw frames with known coefficients, one fixed base person.
                value:
                  user: subject-6
                  fist: [[2700, 2760, 2830, 2900, 2960]]
                  normalization: { coefficients: [[0.075, -60.0], [0.075, -60.0], [0.075, -60.0], [0.075, -60.0], [0.075, -60.0]] }
                  mode: { fixed: BASE_PERSON_ID }
      parameters: [{ $ref: '#/components/parameters/IdempotencyKey' }]
      responses:
        '201':
          description: Stored; `Location` names it.
          headers: { Location: { schema: { type: string }, description: '/v1/calibrations/{id}' } }
          content: { application/json: { schema: { $ref: '#/components/schemas/Calibration' } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
        '409': { $ref: '#/components/responses/Conflict' }
        '408': { $ref: '#/components/responses/RequestTimeout' }
        '413': { $ref: '#/components/responses/PayloadTooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMediaType' }
        '422': { $ref: '#/components/responses/Unprocessable' }
        '429': { $ref: '#/components/responses/RateLimited' }
        '503': { $ref: '#/components/responses/Busy' }
  /v1/calibrations/{id}:
    parameters: [{ $ref: '#/components/parameters/Id' }]
    get:
      tags: [calibrations]
      summary: One calibration with its model.
      security: [{ client: [] }, {}]
      responses:
        '200': { description: The calibration., content: { application/json: { schema: { $ref: '#/components/schemas/Calibration' } } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
    delete:
      tags: [calibrations]
      summary: Delete a calibration (live sessions on it finish with the model they hold).
      security: [{ client: [] }, {}]
      responses:
        '204': { description: Deleted. }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
  /v1/calibrations/{id}/estimate:
    parameters: [{ $ref: '#/components/parameters/Id' }]
    post:
      tags: [calibrations]
      summary: Estimate joint angles for a batch of frames, one estimate per frame in order.
      security: [{ client: [] }, {}]
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: object
              additionalProperties: false
              required: [frames]
              properties:
                frames: { type: array, minItems: 1, maxItems: 10000, items: { $ref: '#/components/schemas/UserSensors' }, description: 'Raw or normalized, as the calibration says; estimated in order as one stream (a stateful estimator or smoothing carries through the batch, the frames taken one nominal period, 1/87.5 s, apart).' }
                estimator: { oneOf: [{ $ref: '#/components/schemas/Estimator' }, { type: 'null' }], description: '`null` or left out: the calibration''s own.' }
                object: { oneOf: [{ $ref: '#/components/schemas/ObjectDims' }, { type: 'null' }], description: 'With `object_shape` only; `null` is the same as leaving it out.' }
                smoothing: { oneOf: [{ $ref: '#/components/schemas/Smoothing' }, { type: 'null' }], description: '`null` or left out: no smoothing.' }
                output: { $ref: '#/components/schemas/Output' }
                hand: { $ref: '#/components/schemas/Hand' }
                splay: { oneOf: [{ type: array, minItems: 1, maxItems: 10000, items: { $ref: '#/components/schemas/Splay' } }, { type: 'null' }], description: 'One per frame; `null` or left out: the resting spread.' }
            examples:
              likelihood:
                value: { frames: [[20.0, 25.0, 30.0, 35.0, 40.0], [60.0, 70.0, 80.0, 90.0, 100.0]], estimator: likelihood }
              euclidean:
                value: { frames: [[60.0, 70.0, 80.0, 90.0, 100.0]], estimator: euclidean }
              correlation:
                value: { frames: [[60.0, 70.0, 80.0, 90.0, 100.0]], estimator: correlation }
              smoothed:
                value: { frames: [[20.0, 25.0, 30.0, 35.0, 40.0], [21.0, 26.0, 31.0, 36.0, 41.0]], smoothing: { min_cutoff_hz: 1.0, beta: 0.02, speed_cutoff_hz: 1.0 } }
              joints:
                value: { frames: [[60.0, 70.0, 80.0, 90.0, 100.0]], output: [angles, openxr], hand: left, splay: [[0.0, 5.0, 0.0, -5.0, -10.0]] }
      responses:
        '200':
          description: Estimates.
          content: { application/json: { schema: { type: object, required: [estimator, estimates], properties: { estimator: { $ref: '#/components/schemas/Estimator' }, estimates: { type: array, items: { $ref: '#/components/schemas/Estimate' } } } } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
        '408': { $ref: '#/components/responses/RequestTimeout' }
        '409': { $ref: '#/components/responses/Conflict' }
        '413': { $ref: '#/components/responses/PayloadTooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMediaType' }
        '429': { $ref: '#/components/responses/RateLimited' }
        '503': { $ref: '#/components/responses/Busy' }
  /v1/calibrations/{id}/enrollment:
    parameters: [{ $ref: '#/components/parameters/Id' }]
    post:
      tags: [calibrations]
      summary: Enroll the user's own trials into a calibration's model, in place.
      description: |
        Any mode may be enrolled; the calibration's mode becomes `enrolled` and its model
        the adapted one, in one write (a refused request changes nothing). Trials add to
        those enrolled before. Every estimate and stream that starts after the answer uses
        the enrolled model, on every server on the database; a stream already open keeps
        the model it started with. See docs/enrollment.md.
      security: [{ client: [] }, {}]
      requestBody:
        required: true
        content:
          application/json:
            schema: { $ref: '#/components/schemas/Enrollment' }
            example: { trials: [{ motion: standard, frames: [[5.0, 6.0, 5.0, 4.0, 4.0], [10.9, 15.5, 14.7, 13.2, 12.5], [16.8, 24.9, 24.5, 22.4, 21.1], [22.7, 34.4, 34.2, 31.5, 29.6], [28.6, 43.8, 43.9, 40.7, 38.2], [34.5, 53.3, 53.6, 49.9, 46.7], [40.5, 62.7, 63.4, 59.1, 55.3], [46.4, 72.2, 73.1, 68.3, 63.8], [52.3, 81.6, 82.8, 77.5, 72.4], [58.2, 91.1, 92.5, 86.6, 80.9], [64.1, 100.5, 102.3, 95.8, 89.5], [70.0, 110.0, 112.0, 105.0, 98.0]] }] }
      parameters: [{ $ref: '#/components/parameters/IdempotencyKey' }]
      responses:
        '200': { description: 'The calibration as GET now gives it, with `enrollment.trials`.', content: { application/json: { schema: { $ref: '#/components/schemas/EnrolledCalibration' } } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
        '408': { $ref: '#/components/responses/RequestTimeout' }
        '409': { $ref: '#/components/responses/Conflict' }
        '413': { $ref: '#/components/responses/PayloadTooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMediaType' }
        '422': { $ref: '#/components/responses/Unprocessable' }
        '429': { $ref: '#/components/responses/RateLimited' }
        '503': { $ref: '#/components/responses/Busy' }
  /v1/calibrations/{id}/stream-tickets:
    parameters: [{ $ref: '#/components/parameters/Id' }]
    post:
      tags: [streaming]
      summary: A ticket that opens this calibration's stream once, without a token in its URL.
      description: |
        Browsers cannot set `Authorization` on a WebSocket, and a token in a URL ends up
        in logs and histories. A client allowed to stream (client token in the header, or
        none needed) asks for a ticket and opens `.../stream?ticket=<ticket>` within
        `expires_in_s` seconds. A ticket is good for this calibration only and is taken
        once by a server; every server sharing the admin token accepts it.
      security: [{ client: [] }, {}]
      responses:
        '201':
          description: A ticket.
          content:
            application/json:
              schema:
                type: object
                required: [ticket, expires_in_s]
                properties:
                  ticket: { type: string }
                  expires_in_s: { type: integer }
              example: { ticket: '1797190496.2f6e...c1.9a0b...77', expires_in_s: 60 }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
  /v1/calibrations/{id}/stream:
    parameters:
      - { $ref: '#/components/parameters/Id' }
      - { name: ticket, in: query, required: false, schema: { type: string }, description: 'A stream ticket (`POST .../stream-tickets`): how a browser opens a stream.' }
      - { name: token, in: query, required: false, schema: { type: string }, description: 'A client token, for clients that can set neither headers nor get a ticket (it ends up in logs: prefer a ticket).' }
      - { name: Upgrade, in: header, required: true, schema: { type: string, enum: [websocket] } }
      - { name: Connection, in: header, required: true, schema: { type: string, enum: [Upgrade] } }
      - { name: Sec-WebSocket-Version, in: header, required: true, schema: { type: string, enum: ['13'] } }
      - { name: Sec-WebSocket-Key, in: header, required: true, schema: { type: string, pattern: '^[A-Za-z0-9+/]{22}==$' }, description: 16 random bytes in base64 (RFC 6455). }
    get:
      tags: [streaming]
      summary: Stream frames over a WebSocket and receive joint angles.
      description: |
        Upgrades to a WebSocket after these checks, in this order, each refused with
        problem+json before the upgrade: the query holds nothing but `token` or
        `ticket` (400); a ticket when given (403 when it is not good for this
        calibration, has expired or was used), else a client token (401/403); the
        `Origin` header when present must be one of `--allowed-origins`, compared after
        normalizing case and default ports (403); the calibration must exist (404);
        fewer than `--max-sessions` live sessions (503 `too_many_sessions`); and the
        request must be a WebSocket upgrade (400).
        Error frames number sensors from 1 (thumb), as REST details do.

        Client text messages:
        - a frame `{"seq": 17, "s": [5 numbers]}` (raw or normalized, as the calibration
          says), optional `"t"` (client time, echoed) and `"splay": [5 numbers]`
          (abduction, degrees, the `Splay` schema; for the joints);
        - control `{"type": "config", "estimator": "likelihood" | "euclidean" |
          "correlation" | "object_shape" | "adaptive"}`, with `"object": {"grip_width",
          "non_grip_width", "grip_depth"}` (cm) for `object_shape` only and optional
          `"smoothing": {"min_cutoff_hz", "beta", "speed_cutoff_hz"}` (One Euro);
          optional `"output"` (the `Output` schema, default `["angles"]`) and `"hand"`
          (`"left"` or `"right"`, default right). A message with `output` or `hand`
          may leave `estimator` out: the estimator in force is kept, its state too. A
          stream starts with its calibration's own estimator (`adaptive` for an adaptive
          calibration, else `likelihood`); `t`, when sent, times the smoothing.

        Server text messages, one per client message, in order:
        - `{"seq": 17, "angles": [[3] x 5], "ratios": {"<motion>": r}}` (and `"t"` when
          sent; `"ratios": {}` for the line methods), shaped like the `Estimate` schema:
          `angles` when the output lists them, a key per joint layout it lists
          (`"openxr"`, `"webxr"`, `"unity"`: lists of `Joint`), `"clamped"` when an
          angle was clamped into its anatomical range;
        - `{"type": "config", "estimator": "euclidean", ...}` acknowledging a control
          message with the settings now in force, `output` and `hand` included when they
          are not the defaults (an estimator the calibration cannot run gets an error
          frame with `conflict`);
        - `{"type": "error", "seq": 17, "code": "invalid_input", "detail": "..."}` for a
          bad message; the session goes on.

        Close codes a session ends with (recorded in `GET /v1/sessions`; the same
        table as in the `ws` module of the server):

        | code | when |
        |------|------|
        | the client's own | the client closed: the server answers with the client's close code (1000 for a normal close) and records it |
        | 1001 | the server is shutting down (every live session gets it) |
        | 1002 | the client broke the WebSocket protocol (e.g. unmasked frames), or closed with a code a close frame may not carry (such as 1005 or 1006) |
        | 1005 | recorded, not sent: the client's close frame carried no code (it is answered with a close frame without one) |
        | 1006 | recorded, not sent: the connection ended without a close frame |
        | 1007 | a text message that is not UTF-8 |
        | 1008 | policy: silent for twice `--ws-idle-timeout` (it is pinged after one), or not reading its answers (more than `--ws-send-queue` answers waiting) |
        | 1009 | a message over `--ws-max-message` bytes (64 KiB by default) |
        | 4001 | the credential the stream was opened with was revoked (its token, or its client deleted): at once on the server that revoked it, within half a second on the others |
        | 4004 | the stream's calibration was erased (`DELETE /v1/users/{user}`) |
        | 4029 | the client sent messages faster than `--ws-max-frame-rate` per second (1000 by default) after a burst of `--ws-frame-burst` (1000); the reason says the limit. The answers to the messages before it are sent first |

        Every session is recorded when it ends.
      security: [{ client: [] }, {}]
      responses:
        '101': { description: Switching to the WebSocket protocol. }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
        '503': { $ref: '#/components/responses/Unavailable' }
  /v1/users/{user}:
    parameters:
      - { name: user, in: path, required: true, schema: { $ref: '#/components/schemas/Name' } }
    delete:
      tags: [calibrations]
      summary: Erase a user's calibrations and the records of their sessions, in one transaction.
      description: |
        The admin erases every calibration of the user; a client erases its own only
        (another client's calibrations of the same user name are not its to see). Live
        streams of the erased calibrations are closed with 4004, at once on this server
        and within half a second on the others on the same database; they leave no
        session record. The answer says what was erased; erasing a user with nothing
        stored erases nothing.
      security: [{ admin: [] }, { client: [] }, {}]
      responses:
        '200':
          description: What was erased.
          content: { application/json: { schema: { $ref: '#/components/schemas/Erased' } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '503': { $ref: '#/components/responses/Busy' }
  /v1/clients:
    get:
      tags: [clients]
      summary: The principals, configured (command line) and stored, with their tokens' ids.
      security: [{ admin: [] }]
      responses:
        '200':
          description: Configured principals first, then stored clients by name. Tokens are listed by id and dates, never by their text.
          content: { application/json: { schema: { type: object, required: [clients], properties: { clients: { type: array, items: { $ref: '#/components/schemas/Client' } } } } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
    post:
      tags: [clients]
      summary: A new client with its first token, shown in this answer only.
      description: |
        The token is 256 random bits drawn by the server (`hf_` and 64 hex digits). Only
        its SHA-256 is stored: keep the answer, it cannot be shown again. Once any client
        has a live token, client endpoints need a token (the open mode ends).
      security: [{ admin: [] }]
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: object
              additionalProperties: false
              required: [name]
              properties:
                name: { $ref: '#/components/schemas/Name' }
                scope: { type: string, enum: [client, admin], default: client, description: '`client` sees its own calibrations only; `admin` sees and manages everything.' }
            example: { name: vr-headset-7 }
      parameters: [{ $ref: '#/components/parameters/IdempotencyKey' }]
      responses:
        '201':
          description: The client and its first token.
          headers: { Location: { schema: { type: string }, description: '/v1/clients/{id}' } }
          content:
            application/json:
              schema:
                type: object
                required: [client, token]
                properties:
                  client: { $ref: '#/components/schemas/Client' }
                  token: { $ref: '#/components/schemas/DrawnToken' }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '409': { $ref: '#/components/responses/Conflict' }
        '408': { $ref: '#/components/responses/RequestTimeout' }
        '413': { $ref: '#/components/responses/PayloadTooLarge' }
        '415': { $ref: '#/components/responses/UnsupportedMediaType' }
        '503': { $ref: '#/components/responses/Busy' }
        '422': { $ref: '#/components/responses/Unprocessable' }
  /v1/clients/{id}:
    parameters: [{ $ref: '#/components/parameters/Id' }]
    get:
      tags: [clients]
      summary: One principal with its tokens' ids.
      security: [{ admin: [] }]
      responses:
        '200': { description: The client., content: { application/json: { schema: { $ref: '#/components/schemas/Client' } } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
    delete:
      tags: [clients]
      summary: Delete a stored client; its tokens are revoked and its streams closed (4001).
      description: 'Its calibrations stay (the admin sees them; `DELETE /v1/users/{user}` erases them). It is gone from the listing and answers 404 from then on; its name stays taken, and its audit entries keep naming it. A configured principal cannot be deleted here (409).'
      security: [{ admin: [] }]
      responses:
        '204': { description: Deleted. }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
        '409': { $ref: '#/components/responses/Conflict' }
        '503': { $ref: '#/components/responses/Busy' }
  /v1/clients/{id}/tokens:
    parameters: [{ $ref: '#/components/parameters/Id' }]
    post:
      tags: [clients]
      summary: Another token for the client (rotation; the old ones work until revoked), shown in this answer only.
      security: [{ admin: [] }]
      parameters: [{ $ref: '#/components/parameters/IdempotencyKey' }]
      responses:
        '201': { description: The new token., content: { application/json: { schema: { $ref: '#/components/schemas/DrawnToken' } } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
        '409': { $ref: '#/components/responses/Conflict' }
        '503': { $ref: '#/components/responses/Busy' }
        '422': { $ref: '#/components/responses/Unprocessable' }
  /v1/clients/{id}/tokens/{token_id}:
    parameters:
      - { $ref: '#/components/parameters/Id' }
      - { name: token_id, in: path, required: true, schema: { type: string }, description: The token's id (`id` in the answer that drew it; not its text). }
    delete:
      tags: [clients]
      summary: Revoke a token.
      description: |
        Refused on the next request on every server (each request looks the token up),
        and the streams opened with it are closed with 4001: at once on this server,
        within half a second on the others (each polls for revocations). Revoking a
        revoked token again changes nothing (204).
      security: [{ admin: [] }]
      responses:
        '204': { description: Revoked. }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
        '404': { $ref: '#/components/responses/NotFound' }
        '409': { $ref: '#/components/responses/Conflict' }
        '503': { $ref: '#/components/responses/Busy' }
  /v1/audit:
    get:
      tags: [clients]
      summary: The audit log, newest first.
      description: |
        Every admin action and every calibration create, enrollment, delete and user
        erasure. An entry of a change is written in the change's own transaction, so
        each committed change has exactly one and no entry exists without its change;
        a change refused by a rule (a duplicate, an unknown id, unusable input) has an
        entry whose outcome is the problem code. Requests without a valid token are not
        recorded. Entries are kept for `--audit-retention` (365 days by default).
      security: [{ admin: [] }]
      parameters:
        - { name: limit, in: query, required: false, schema: { type: integer, minimum: 1, maximum: 1000, default: 100 } }
        - { name: before, in: query, required: false, schema: { type: integer, minimum: 1, maximum: 9223372036854775807 }, description: 'Entries with a smaller `seq` only: the next page after an entry.' }
        - { name: principal, in: query, required: false, schema: { type: string } }
        - { name: action, in: query, required: false, schema: { type: string }, description: 'E.g. `calibration.create`.' }
        - { name: object, in: query, required: false, schema: { type: string } }
      responses:
        '200':
          description: Entries.
          content: { application/json: { schema: { type: object, required: [entries], properties: { entries: { type: array, items: { $ref: '#/components/schemas/AuditEntry' } } } } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
  /v1/sessions:
    get:
      tags: [streaming]
      summary: Live sessions and the most recently finished ones.
      security: [{ admin: [] }]
      parameters:
        - { name: limit, in: query, required: false, schema: { type: integer, minimum: 1, maximum: 1000, default: 100 } }
      responses:
        '200':
          description: 'live: id, calibration_id, started_at, frames, errors; recent: the same with ended_at and close_code.'
          content: { application/json: { schema: { type: object, properties: { live: { type: array }, recent: { type: array } } } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '401': { $ref: '#/components/responses/Unauthorized' }
        '403': { $ref: '#/components/responses/Forbidden' }
  /:
    get:
      tags: [discovery]
      summary: Index of the server's links (the panel, the docs, the contract, health).
      description: |
        A small HTML page, or, when `Accept` ranks `application/json` above `text/html`,
        the same links as JSON. Sent with `Vary: Accept`.
      responses:
        '200':
          description: The index.
          content:
            text/html: { schema: { type: string } }
            application/json:
              example: { name: handfit, version: 0.1.0, links: { admin: /admin/, docs: /docs, openapi: /openapi.yaml, health: /healthz, ready: /readyz, metrics: /metrics, api: /v1/base-persons } }
        '400': { $ref: '#/components/responses/InvalidInput' }
  /openapi.yaml:
    get:
      tags: [discovery]
      summary: This contract, exactly as the server was built with it.
      responses:
        '200': { description: The OpenAPI document (its YAML text parses to this object)., content: { application/yaml: { schema: { type: object, required: [openapi, info, paths] } } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
  /docs:
    get:
      tags: [discovery]
      summary: The operations of this contract as a page (method, path, summary, token needed).
      responses:
        '200': { description: An HTML page., content: { text/html: { schema: { type: string } } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
  /admin:
    get:
      tags: [admin panel]
      summary: Redirects to `/admin/`.
      responses:
        '308': { description: To the panel., headers: { Location: { schema: { type: string }, description: '/admin/' } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
  /admin/:
    get:
      tags: [admin panel]
      summary: The web admin panel (HTML; it asks for the admin token and uses the REST API above).
      description: |
        The panel's files are embedded in the binary. Every answer under `/admin/`, `/`,
        `/docs` and `/openapi.yaml` carries `Content-Security-Policy` (scripts, styles
        and connections from this origin only, no inline script, `frame-ancestors
        'none'`), `X-Content-Type-Options: nosniff`, `X-Frame-Options: DENY` and
        `Referrer-Policy: no-referrer`. The token typed into the panel is kept in the
        browser's `sessionStorage` and sent only in the `Authorization` header.
      responses:
        '200': { description: The panel's page., content: { text/html: { schema: { type: string } } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
  /admin/{file}:
    parameters:
      - { name: file, in: path, required: true, schema: { type: string }, example: app.js }
    get:
      tags: [admin panel]
      summary: One of the panel's files (its stylesheet and JavaScript modules).
      responses:
        '200':
          description: The file, typed by its extension.
          content:
            text/javascript: { schema: { type: string } }
            text/css: { schema: { type: string } }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '404': { $ref: '#/components/responses/NotFound' }
  /admin/recordings:
    get:
      tags: [admin panel]
      summary: The bundled recordings (`profiles/*.recording.json`, embedded), which the panel's live view streams.
      responses:
        '200':
          description: 'The files, by name: `file`, `name` (the file name without `.recording.json`), `bytes`.'
          content:
            application/json:
              example: { recordings: [{ file: user-17.6.recording.json, name: user-17.6, bytes: 398342 }, { file: user-19.1.recording.json, name: user-19.1, bytes: 339023 }] }
        '400': { $ref: '#/components/responses/InvalidInput' }
  /admin/recordings/{file}:
    parameters:
      - { name: file, in: path, required: true, schema: { type: string }, example: user-17.6.recording.json }
    get:
      tags: [admin panel]
      summary: One bundled recording, as the file holds it (a bare `Recording`; normalized sensor values and true angles).
      responses:
        '200': { description: The recording., content: { application/json: { schema: { $ref: '#/components/schemas/Recording' } } } }
        '400': { $ref: '#/components/responses/InvalidInput' }
        '404': { $ref: '#/components/responses/NotFound' }
