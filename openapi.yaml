openapi: 3.1.0
info:
  title: besd
  description: 'Cost-aware multi-fidelity Bayesian optimisation as a service (BESD). Every error is `{"error": {"code", "message"}}`. A bearer token is needed only when the server runs with --token or --tokens; the bearer scheme says which role each operation needs.'
  license:
    name: MIT OR Apache-2.0
    identifier: MIT OR Apache-2.0
  version: 0.1.0
paths:
  /:
    get:
      tags:
      - dashboard
      operationId: dashboard_index
      responses:
        '200':
          description: every study with its latest recommendation, as HTML
          content:
            text/html: {}
        '401':
          description: missing or wrong credentials (pages answer with the sign-in form)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - read
  /acquisition:
    post:
      tags:
      - model
      operationId: acquisition
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/AcquisitionRequest'
        required: true
      responses:
        '200':
          description: acquisition values
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/AcquisitionResponse'
        '400':
          description: malformed JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '401':
          description: missing or wrong bearer token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: no such study
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '409':
          description: 'model_not_ready: no observation yet'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '413':
          description: body over 1 MiB
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '415':
          description: not JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: θ outside the box, τ not a budget, too many points
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '500':
          description: the model computation failed
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - read
  /admin/backup:
    post:
      tags:
      - service
      operationId: backup
      requestBody:
        content:
          application/json:
            schema:
              oneOf:
              - type: 'null'
              - $ref: '#/components/schemas/BackupRequest'
      responses:
        '201':
          description: the copy is written and passed its integrity check
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/BackupReport'
        '401':
          description: missing or wrong bearer token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '409':
          description: 'a file of that name exists: a backup never overwrites'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: invalid name
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: 'storage unavailable: the copy could not be written or checked'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - admin
  /healthz:
    get:
      tags:
      - service
      operationId: healthz
      responses:
        '200':
          description: the server is up (no token needed)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Health'
  /login:
    get:
      tags:
      - dashboard
      operationId: sign_in_form
      parameters:
      - name: next
        in: query
        description: 'Where to go after signing in: a path on this server.'
        required: false
        schema:
          type: string
      responses:
        '200':
          description: the sign-in form (HTML)
          content:
            text/html: {}
        '303':
          description: 'no token is needed: straight on to `next`'
        '422':
          description: invalid query
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
    post:
      tags:
      - dashboard
      operationId: sign_in
      requestBody:
        content:
          application/x-www-form-urlencoded:
            schema:
              $ref: '#/components/schemas/SignIn'
        required: true
      responses:
        '303':
          description: 'signed in: the session cookie is set, on to `next`'
        '401':
          description: 'wrong token: the form again (HTML)'
          content:
            text/html: {}
        '413':
          description: body over 1 MiB
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '415':
          description: not a form
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: the form lacks the token or has unknown fields
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
  /metrics:
    get:
      tags:
      - service
      operationId: metrics
      responses:
        '200':
          description: Prometheus text exposition
          content:
            text/plain:
              schema:
                type: string
        '401':
          description: missing or wrong bearer token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - read
  /observe:
    post:
      tags:
      - observations
      operationId: observe
      parameters:
      - name: Idempotency-Key
        in: header
        description: 'retry-safe key: 1 to 255 visible ASCII characters'
        required: false
        schema:
          type:
          - string
          - 'null'
          pattern: ^[!-~]{1,255}$
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/ObserveRequest'
        required: true
      responses:
        '200':
          description: stored (or an identical repeat)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ObserveResponse'
        '400':
          description: malformed JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '401':
          description: missing or wrong bearer token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: no such study or trial
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '409':
          description: another result for that budget exists, or the Idempotency-Key is reused or in flight
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '413':
          description: body over 1 MiB
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '415':
          description: not JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: invalid observation (θ outside the box, τ not a budget or above the trial's, |y| > 1e12, negative y_var...)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - write
  /openapi.yaml:
    get:
      tags:
      - service
      operationId: get_openapi
      responses:
        '200':
          description: this document
          content:
            application/yaml:
              schema:
                type: object
        '401':
          description: missing or wrong bearer token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - read
  /predict:
    post:
      tags:
      - model
      operationId: predict
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/PredictRequest'
        required: true
      responses:
        '200':
          description: posterior of f
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/PredictResponse'
        '400':
          description: malformed JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '401':
          description: missing or wrong bearer token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: no such study
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '409':
          description: 'model_not_ready: no observation yet'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '413':
          description: body over 1 MiB
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '415':
          description: not JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: θ outside the box, τ not a budget, too many points
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '500':
          description: the model computation failed
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - read
  /recommendation:
    get:
      tags:
      - model
      operationId: get_recommendation
      parameters:
      - name: study
        in: query
        required: true
        schema:
          type: string
          pattern: ^[A-Za-z0-9._-]{1,64}$
      responses:
        '200':
          description: the design believed best at τ_max
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/RecommendationView'
        '401':
          description: missing or wrong bearer token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: no such study
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '409':
          description: 'model_not_ready: no observation yet'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: invalid query
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '500':
          description: the model computation failed
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - read
  /studies:
    get:
      tags:
      - studies
      operationId: list_studies
      responses:
        '200':
          description: every study
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/StudyList'
        '401':
          description: missing or wrong bearer token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - read
    post:
      tags:
      - studies
      operationId: create_study
      parameters:
      - name: Idempotency-Key
        in: header
        description: 'retry-safe key: 1 to 255 visible ASCII characters'
        required: false
        schema:
          type:
          - string
          - 'null'
          pattern: ^[!-~]{1,255}$
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/CreateStudy'
        required: true
      responses:
        '200':
          description: an identical study exists
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/StudyView'
        '201':
          description: created
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/StudyView'
        '400':
          description: malformed JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '401':
          description: missing or wrong bearer token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '409':
          description: the name exists with another spec, or the Idempotency-Key is reused or in flight
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '413':
          description: body over 1 MiB
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '415':
          description: not JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: invalid specification
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - write
  /studies/import:
    post:
      tags:
      - studies
      operationId: import_study
      parameters:
      - name: name
        in: query
        description: 'The name to import under (default: the document''s `name`).'
        required: false
        schema:
          type: string
      requestBody:
        description: a document from GET /studies/{name}/export
        content:
          application/json:
            schema:
              type: object
        required: true
      responses:
        '201':
          description: 'recreated: it answers as the exported study did'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/StudyView'
        '400':
          description: malformed JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '401':
          description: missing or wrong bearer token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '409':
          description: 'a study of that name exists: nothing was written'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: 'another format or version (`unsupported_export`), or a damaged document (`invalid_export`), or an invalid name: nothing was written'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - admin
  /studies/{name}:
    get:
      tags:
      - studies
      operationId: get_study
      parameters:
      - name: name
        in: path
        description: study name
        required: true
        schema:
          type: string
      responses:
        '200':
          description: the study
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/StudyView'
        '401':
          description: missing or wrong bearer token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: no such study
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - read
    delete:
      tags:
      - studies
      operationId: delete_study
      parameters:
      - name: name
        in: path
        description: study name
        required: true
        schema:
          type: string
      responses:
        '204':
          description: the study and its whole history are gone
        '401':
          description: missing or wrong bearer token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: no such study
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - admin
  /studies/{name}/dashboard:
    get:
      tags:
      - dashboard
      operationId: study_dashboard
      parameters:
      - name: name
        in: path
        description: study name
        required: true
        schema:
          type: string
      - name: x
        in: query
        description: Index of the horizontal dimension (default 0).
        required: false
        schema:
          type: integer
          minimum: 0
      - name: y
        in: query
        description: |-
          Index of the vertical dimension (default 1; none for a one-dimensional study, whose
          plane is θ against the budget).
        required: false
        schema:
          type: integer
          minimum: 0
      responses:
        '200':
          description: the study's page (HTML that reloads itself)
          content:
            text/html: {}
        '401':
          description: missing or wrong credentials (pages answer with the sign-in form)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: no such study
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: 'invalid query: x and y must be two different dimensions'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '500':
          description: the model computation failed
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - read
  /studies/{name}/export:
    get:
      tags:
      - studies
      operationId: export_study
      parameters:
      - name: name
        in: path
        description: study name
        required: true
        schema:
          type: string
      responses:
        '200':
          description: 'the study as one document (`format` "besd-study", `version` 1): its stored spec, trials with states and leases, observations, fits and recommendation history, each as stored'
          content:
            application/json:
              schema:
                type: object
        '401':
          description: missing or wrong bearer token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: no such study
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - read
  /studies/{name}/model:
    get:
      tags:
      - model
      operationId: get_model
      parameters:
      - name: name
        in: path
        description: study name
        required: true
        schema:
          type: string
      responses:
        '200':
          description: the fitted hyperparameters
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ModelView'
        '401':
          description: missing or wrong bearer token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: no such study
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '409':
          description: 'model_not_ready: no observation yet'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '500':
          description: the model computation failed
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - read
  /studies/{name}/observations:
    get:
      tags:
      - observations
      operationId: list_observations
      parameters:
      - name: name
        in: path
        description: study name
        required: true
        schema:
          type: string
      - name: format
        in: query
        description: '`json` (default) or `csv`.'
        required: false
        schema:
          type: string
          enum:
          - json
          - csv
      - name: after
        in: query
        description: Only observations with a larger id (pagination).
        required: false
        schema:
          type: integer
          format: int64
      - name: limit
        in: query
        description: 'At most this many (default: all).'
        required: false
        schema:
          type: integer
          format: int64
          minimum: 1
      responses:
        '200':
          description: the history in id order; with format=csv one row per observation and one column per parameter
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ObservationList'
            text/csv:
              schema:
                type: string
        '401':
          description: missing or wrong bearer token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: no such study
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: invalid query
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - read
  /studies/{name}/observations.svg:
    get:
      tags:
      - dashboard
      operationId: observations_picture
      parameters:
      - name: name
        in: path
        description: study name
        required: true
        schema:
          type: string
      responses:
        '200':
          description: observations against cumulative cost by budget, with the recommendation's predicted mean
          content:
            image/svg+xml: {}
        '401':
          description: missing or wrong credentials (pages answer with the sign-in form)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: no such study
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - read
  /studies/{name}/path.svg:
    get:
      tags:
      - dashboard
      operationId: path_picture
      parameters:
      - name: name
        in: path
        description: study name
        required: true
        schema:
          type: string
      - name: x
        in: query
        description: Index of the horizontal dimension (default 0).
        required: false
        schema:
          type: integer
          minimum: 0
      - name: y
        in: query
        description: |-
          Index of the vertical dimension (default 1; none for a one-dimensional study, whose
          plane is θ against the budget).
        required: false
        schema:
          type: integer
          minimum: 0
      responses:
        '200':
          description: the recommendation's path in θ, over the task's map when there is one
          content:
            image/svg+xml: {}
        '401':
          description: missing or wrong credentials (pages answer with the sign-in form)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: no such study
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: 'invalid query: x and y must be two different dimensions'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - read
  /studies/{name}/posterior.svg:
    get:
      tags:
      - dashboard
      operationId: posterior_picture
      parameters:
      - name: name
        in: path
        description: study name
        required: true
        schema:
          type: string
      - name: x
        in: query
        description: Index of the horizontal dimension (default 0).
        required: false
        schema:
          type: integer
          minimum: 0
      - name: y
        in: query
        description: |-
          Index of the vertical dimension (default 1; none for a one-dimensional study, whose
          plane is θ against the budget).
        required: false
        schema:
          type: integer
          minimum: 0
      responses:
        '200':
          description: the posterior mean at τ_max over two dimensions, with the observations
          content:
            image/svg+xml: {}
        '401':
          description: missing or wrong credentials (pages answer with the sign-in form)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: no such study
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: 'invalid query: x and y must be two different dimensions'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '500':
          description: the model computation failed
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - read
  /studies/{name}/trials:
    get:
      tags:
      - trials
      operationId: list_trials
      parameters:
      - name: name
        in: path
        description: study name
        required: true
        schema:
          type: string
      - name: state
        in: query
        description: Only trials in this state.
        required: false
        schema:
          $ref: '#/components/schemas/StateName'
      - name: after
        in: query
        description: Only trials with a larger id (pagination).
        required: false
        schema:
          type: integer
          format: int64
      - name: limit
        in: query
        description: At most this many (1–10000, default 1000).
        required: false
        schema:
          type: integer
          format: int64
          maximum: 10000
          minimum: 1
      responses:
        '200':
          description: trials in id order
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TrialList'
        '401':
          description: missing or wrong bearer token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: no such study
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: invalid query
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - read
  /suggest:
    post:
      tags:
      - trials
      operationId: suggest
      parameters:
      - name: Idempotency-Key
        in: header
        description: 'retry-safe key: 1 to 255 visible ASCII characters'
        required: false
        schema:
          type:
          - string
          - 'null'
          pattern: ^[!-~]{1,255}$
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/SuggestRequest'
        required: true
      responses:
        '200':
          description: trials to run
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SuggestResponse'
        '400':
          description: malformed JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '401':
          description: missing or wrong bearer token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: no such study
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '409':
          description: Idempotency-Key reused with another body or in flight
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '413':
          description: body over 1 MiB
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '415':
          description: not JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: invalid request (count outside 1–100, bad name...)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '500':
          description: the model computation failed
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - write
  /trials:
    post:
      tags:
      - trials
      operationId: enqueue_trial
      parameters:
      - name: Idempotency-Key
        in: header
        description: 'retry-safe key: 1 to 255 visible ASCII characters'
        required: false
        schema:
          type:
          - string
          - 'null'
          pattern: ^[!-~]{1,255}$
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/EnqueueRequest'
        required: true
      responses:
        '201':
          description: queued
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TrialView'
        '400':
          description: malformed JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '401':
          description: missing or wrong bearer token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: no such study
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '409':
          description: Idempotency-Key reused with another body or in flight
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '413':
          description: body over 1 MiB
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '415':
          description: not JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: θ outside the box or τ not a budget
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - write
  /trials/{id}/abandon:
    post:
      tags:
      - trials
      operationId: abandon_trial
      parameters:
      - name: id
        in: path
        description: trial id
        required: true
        schema:
          type: integer
          format: int64
      responses:
        '200':
          description: 'abandoned: no longer a fantasy; a late result is still accepted'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TrialView'
        '401':
          description: missing or wrong bearer token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: no such trial
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '409':
          description: the trial is already finished or expired
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - write
  /trials/{id}/fail:
    post:
      tags:
      - trials
      operationId: fail_trial
      parameters:
      - name: id
        in: path
        description: trial id
        required: true
        schema:
          type: integer
          format: int64
      requestBody:
        content:
          application/json:
            schema:
              oneOf:
              - type: 'null'
              - $ref: '#/components/schemas/FailRequest'
      responses:
        '200':
          description: 'failed: no longer a fantasy'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TrialView'
        '400':
          description: malformed JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '401':
          description: missing or wrong bearer token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: no such trial
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '409':
          description: the trial is already finished or expired
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '413':
          description: body over 1 MiB
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '415':
          description: not JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '422':
          description: invalid reason
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - write
  /trials/{id}/heartbeat:
    post:
      tags:
      - trials
      operationId: heartbeat_trial
      parameters:
      - name: id
        in: path
        description: trial id
        required: true
        schema:
          type: integer
          format: int64
      responses:
        '200':
          description: the lease is extended by its length
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TrialView'
        '401':
          description: missing or wrong bearer token
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '403':
          description: the token lacks the role or the study prefix
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '404':
          description: no such trial
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '409':
          description: the trial has no live lease (finished, expired or queued)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
        '503':
          description: storage unavailable
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorBody'
      security:
      - {}
      - bearer:
        - write
components:
  schemas:
    AcquisitionRequest:
      type: object
      required:
      - study
      - points
      properties:
        discretization:
          type:
          - array
          - 'null'
          items:
            $ref: '#/components/schemas/ThetaIn'
          description: |-
            Θ′ to use exactly (each θ′ valid for the space, as an array in space order or an
            object by name, evaluated at τ_max); default: the engine's own.
          maxItems: 10000
          minItems: 1
        points:
          type: array
          items:
            $ref: '#/components/schemas/PointIn'
          description: Candidates z = (θ, τ), 1 to 10000.
          maxItems: 10000
          minItems: 1
        study:
          type: string
          pattern: ^[A-Za-z0-9._-]{1,64}$
      additionalProperties: false
    AcquisitionResponse:
      type: object
      required:
      - gis
      - gis_per_cost
      properties:
        gis:
          type: array
          items:
            type: number
            format: double
          description: Gain in score GiS(z) of each candidate.
        gis_per_cost:
          type: array
          items:
            type: number
            format: double
          description: GiS(z) / cost(τ).
    BackupReport:
      type: object
      description: What the backup wrote.
      required:
      - path
      - bytes
      - integrity
      - studies
      - observations
      properties:
        bytes:
          type: integer
          format: int64
          minimum: 0
        integrity:
          type: string
          description: 'Always `ok`: a copy that fails `PRAGMA integrity_check` is an error instead.'
        observations:
          type: integer
          format: int64
        path:
          type: string
          description: Where the copy is, on the server's machine.
        studies:
          type: integer
          format: int64
    BackupRequest:
      type: object
      properties:
        name:
          type:
          - string
          - 'null'
          description: |-
            The copy's file name in the backup directory: 1 to 128 of A-Z a-z 0-9 . _ -, not
            starting with a dot (default `besd-<UTC time>.db`).
          pattern: ^[A-Za-z0-9_-][A-Za-z0-9._-]{0,127}$
      additionalProperties: false
    BestObservedView:
      allOf:
      - $ref: '#/components/schemas/ThetaView'
      - type: object
        required:
        - tau
        - y
        properties:
          tau:
            type: integer
            format: int64
            minimum: 0
          y:
            type: number
            format: double
      description: The best observation, at τ_max when there is one there.
    BudgetCost:
      type: object
      description: What one budget has cost so far.
      required:
      - tau
      - unit_cost
      - completed_trials
      - imports
      - cost
      properties:
        completed_trials:
          type: integer
          format: int64
        cost:
          type: number
          format: double
        imports:
          type: integer
          format: int64
        tau:
          type: integer
          format: int64
          minimum: 0
        unit_cost:
          type: number
          format: double
    CreateStudy:
      type: object
      description: POST /studies.
      required:
      - name
      - space
      - budgets
      - goal
      properties:
        budgets:
          type: array
          items:
            type: integer
            format: int64
            minimum: 0
          description: 1 to 1000 strictly increasing positive integers τ₁ < … < τ_max.
          maxItems: 1000
          minItems: 1
        checkpoints:
          type:
          - boolean
          - 'null'
          description: One run to τ_max reports every smaller budget it passes (default false).
        costs:
          type:
          - array
          - 'null'
          items:
            type: number
            format: double
          description: One cost per budget, each between 1e-12 and 1e20; defaults to the budgets.
        fidelity_kernel:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/FidelityKernel'
            description: |-
              The model's budget feature: `linear` is the paper's kernel, `power` learns
              g(τ) = (τ/τ_max)^β, `quadratic` adds g², `shared` adds a learning curve every design
              shares, `auto` picks among them at every refit (docs/model.md). Left out, a new study
              gets `auto` and an existing one (the same create again) keeps its own.
        goal:
          $ref: '#/components/schemas/Goal'
        initial_design:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/InitialDesign'
            description: |-
              How the study starts: a number of Latin-hypercube points (1–10000), each run at every
              budget, or `cost_aware` (docs/acquisition.md). Left out, a new study is `cost_aware`
              and an existing one (the same create again) keeps its own.
        lease_seconds:
          type:
          - integer
          - 'null'
          format: int64
          description: Default lease of a handed-out trial in seconds (default 3600; 1 s to a year).
          maximum: 31536000
          minimum: 1
        name:
          type: string
          description: '`[A-Za-z0-9._-]{1,64}`, not `.` or `..`.'
          pattern: ^[A-Za-z0-9._-]{1,64}$
        recommend_from:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/RecommendFrom'
            description: |-
              Where a besd study's recommendation comes from: `space` (the paper's argmax of the
              posterior mean at τ_max over Θ) or `long_runs` (over the θs run to at least half of
              τ_max). Left out, a new checkpointed study gets `long_runs`, any other `space`, and an
              existing one keeps its own. Only besd has the choice.
        seed:
          type:
          - integer
          - 'null'
          format: int64
          description: Default 0, so identical creates match.
          minimum: 0
        space:
          type: array
          items:
            $ref: '#/components/schemas/Param'
          description: |-
            1 to 1000 parameters with distinct names: floats, ints (each optionally on a log
            scale) and categories.
          maxItems: 1000
          minItems: 1
        strategy:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/Strategy'
        task:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/Task'
      additionalProperties: false
    EnqueueRequest:
      type: object
      description: 'POST /trials: a trial the user chose; the next /suggest hands it out first.'
      required:
      - study
      - tau
      properties:
        params:
          type:
          - object
          - 'null'
          description: θ keyed by parameter name (or give `theta`).
          additionalProperties:
            $ref: '#/components/schemas/ParamValue'
          propertyNames:
            type: string
        study:
          type: string
          pattern: ^[A-Za-z0-9._-]{1,64}$
        tau:
          type: integer
          format: int64
          minimum: 0
        theta:
          type:
          - array
          - 'null'
          items:
            $ref: '#/components/schemas/ParamValue'
          description: |-
            In space order: numbers, integers for int parameters, strings for categories (or give
            `params`).
      additionalProperties: false
    ErrorBody:
      type: object
      description: The body of every error answer.
      required:
      - error
      properties:
        error:
          $ref: '#/components/schemas/ErrorDetail'
    ErrorDetail:
      type: object
      required:
      - code
      - message
      properties:
        code:
          type: string
          description: A stable snake_case identifier, e.g. `invalid_theta`, `study_not_found`.
        message:
          type: string
          description: What went wrong and why, for a person.
    FailRequest:
      type: object
      description: 'The body is optional: a bare POST fails the trial without a reason.'
      properties:
        reason:
          type:
          - string
          - 'null'
          description: Why the run failed (at most 2000 characters).
          maxLength: 2000
      additionalProperties: false
    FidelityForm:
      type: string
      description: 'The form of a fitted model: what `auto` resolved to.'
      enum:
      - linear
      - power
      - quadratic
      - shared
    FidelityKernel:
      type: string
      description: |-
        Which budget feature a study's model uses. `auto` fits every form at every refit and keeps
        the one whose MAP objective, penalised by ½ ln n per extra hyperparameter, is lowest (ties
        go to the simpler), a quadratic fit only if it correlates every budget positively with
        τ_max, so the choice is a deterministic function of the fit's data.
      enum:
      - linear
      - power
      - quadratic
      - shared
      - auto
    Goal:
      type: string
      description: Whether the score is a cost to minimise or a reward to maximise.
      enum:
      - minimize
      - maximize
    Health:
      type: object
      required:
      - status
      properties:
        status:
          type: string
          description: Always "ok" when the server answers.
    InitialDesign:
      oneOf:
      - type: integer
        description: points, each run at every budget
        maximum: 10000
        minimum: 1
      - type: string
        enum:
        - cost_aware
    ModelSnapshot:
      type: object
      description: 'The fitted model, in the terms of docs/model.md: enough to recompute the posterior.'
      required:
      - prior_mean
      - signal_variance
      - length_scales
      - fidelity_kernel
      - tau_exponent
      - shared_variance
      - tau_covariance
      - tau_scale
      - noise_variance
      - jitter
      - n
      properties:
        fidelity_kernel:
          $ref: '#/components/schemas/FidelityForm'
          description: |-
            The budget feature's form: φ(τ) = (1, g) with g = (τ/τ_scale)^β (β = 1 for `linear`),
            or (1, g, g²) for `quadratic`.
        jitter:
          type: number
          format: double
        length_scales:
          type: array
          items:
            type: number
            format: double
          description: ρ_j in θ's units.
        n:
          type: integer
          description: Observations in the fit.
          minimum: 0
        noise_variance:
          type: number
          format: double
          description: λ.
        prior_mean:
          type: number
          format: double
          description: m, the constant prior mean (the mean of the fit's y; profiled in the `shared` form).
        shared_variance:
          type: number
          format: double
          description: |-
            σ_c², the variance of the learning curve every design shares: the kernel adds
            σ_c² (g(τ) − 1)(g(τ′) − 1) (0 but in the `shared` form).
        signal_variance:
          type: number
          format: double
          description: σ², the prior variance of f at τ_max.
        tau_covariance:
          type: array
          items:
            type: array
            items:
              type: number
              format: double
          description: S (2×2, or 3×3 for `quadratic`), normalised so that φ(τ_max)ᵀ S φ(τ_max) = 1.
        tau_exponent:
          type: number
          format: double
          description: β, the exponent of the budget feature.
        tau_scale:
          type: number
          format: double
          description: τ_max.
    ModelView:
      allOf:
      - $ref: '#/components/schemas/ModelSnapshot'
      - type: object
        properties:
          fitted_at:
            type:
            - string
            - 'null'
            description: RFC 3339 time of the fit in use; null before the first fit is stored.
      description: The fitted model and when it was fitted.
    ObservationList:
      type: object
      required:
      - observations
      properties:
        observations:
          type: array
          items:
            $ref: '#/components/schemas/ObservationView'
    ObservationView:
      allOf:
      - $ref: '#/components/schemas/ThetaView'
      - type: object
        required:
        - id
        - tau
        - y
        - created_at
        properties:
          created_at:
            type: string
            description: RFC 3339.
          id:
            type: integer
            format: int64
          tau:
            type: integer
            format: int64
            minimum: 0
          trial:
            type:
            - integer
            - 'null'
            format: int64
            description: The trial it answers; null for an import.
          y:
            type: number
            format: double
          y_var:
            type:
            - number
            - 'null'
            format: double
    ObserveRequest:
      type: object
      description: |-
        POST /observe, in one of three forms: `{study, trial, y, y_var?}` (the trial's budget,
        or `tau` for a smaller one it passed), `{study, trial, results: [{tau, y, y_var?}]}`, or
        without a trial `{study, theta, tau, y, y_var?}` (an import: always a new replicate).
      required:
      - study
      properties:
        params:
          type:
          - object
          - 'null'
          description: An import's θ keyed by parameter name (or give `theta`).
          additionalProperties:
            $ref: '#/components/schemas/ParamValue'
          propertyNames:
            type: string
        results:
          type:
          - array
          - 'null'
          items:
            $ref: '#/components/schemas/ResultItem'
          minItems: 1
        study:
          type: string
          pattern: ^[A-Za-z0-9._-]{1,64}$
        tau:
          type:
          - integer
          - 'null'
          format: int64
          minimum: 1
        theta:
          type:
          - array
          - 'null'
          items:
            $ref: '#/components/schemas/ParamValue'
          description: |-
            An import's θ in space order: numbers, integers for int parameters, strings for
            categories (or give `params`).
        trial:
          type:
          - integer
          - 'null'
          format: int64
        y:
          type:
          - number
          - 'null'
          format: double
          maximum: 1000000000000
          minimum: -1000000000000
        y_var:
          type:
          - number
          - 'null'
          format: double
          description: Within-environment variance of y (≥ 0).
          minimum: 0
      additionalProperties: false
    ObserveResponse:
      type: object
      required:
      - observations
      - n
      properties:
        n:
          type: integer
          format: int64
          description: Observations of the study when they were stored.
        observations:
          type: array
          items:
            type: integer
            format: int64
          description: The ids of the observations this post stands for.
    Param:
      type: object
      description: |-
        One parameter of Θ: `{"name", "type"?: "float", "low", "high", "scale"?}`, the same with
        `"type": "int"` (integer bounds), or `{"name", "type": "categorical", "choices": [..]}`.
        Without `type` a parameter is a float on a linear scale, as before parameter types existed.
      required:
      - name
      properties:
        choices:
          type:
          - array
          - 'null'
          items:
            type: string
          description: |-
            Categorical only (required there): 1 to 64 distinct non-empty strings of at most 200
            characters. A choice travels as its string; the engine holds its index.
          maxItems: 64
          minItems: 1
        high:
          type:
          - number
          - 'null'
          format: double
          maximum: 1e100
          minimum: -1e100
        low:
          type:
          - number
          - 'null'
          format: double
          description: |-
            Float and int only (required there): within ±1e100 and high − low ≥ 1e-100; integers
            within ±2^53 for int; > 0 on a log scale.
          maximum: 1e100
          minimum: -1e100
        name:
          type: string
          minLength: 1
        scale:
          $ref: '#/components/schemas/Scale'
          description: |-
            Float and int only: `linear` (the default) or `log` (needs low > 0 and
            ln(high / low) ≥ 1e-9).
        type:
          $ref: '#/components/schemas/ParamType'
          description: '`float` (the default), `int` or `categorical`.'
      additionalProperties: false
    ParamType:
      type: string
      description: What kind of values a parameter takes.
      enum:
      - float
      - int
      - categorical
    ParamValue:
      oneOf:
      - type: integer
        format: int64
      - type: number
        format: double
      - type: string
      description: |-
        One coordinate of θ on the wire: an integer (int parameters; accepted for floats too), a
        number (float; an int also accepts a whole number such as 3.0) or a string (one of a
        categorical parameter's choices).
    PointIn:
      type: object
      description: A point (θ, τ) of the study, θ given as `theta` or as `params` (exactly one).
      required:
      - tau
      properties:
        params:
          type:
          - object
          - 'null'
          description: θ keyed by parameter name.
          additionalProperties:
            $ref: '#/components/schemas/ParamValue'
          propertyNames:
            type: string
        tau:
          type: integer
          format: int64
          minimum: 0
        theta:
          type:
          - array
          - 'null'
          items:
            $ref: '#/components/schemas/ParamValue'
          description: 'In space order: numbers, integers for int parameters, strings for categories.'
      additionalProperties: false
    PredictRequest:
      type: object
      required:
      - study
      - points
      properties:
        points:
          type: array
          items:
            $ref: '#/components/schemas/PointIn'
          description: 1 to 10000 points.
          maxItems: 10000
          minItems: 1
        study:
          type: string
          pattern: ^[A-Za-z0-9._-]{1,64}$
      additionalProperties: false
    PredictResponse:
      type: object
      required:
      - mean
      - variance
      properties:
        mean:
          type: array
          items:
            type: number
            format: double
          description: Posterior mean of f at each point (no noise, no fantasies).
        variance:
          type: array
          items:
            type: number
            format: double
          description: Posterior variance of f at each point.
    RecommendFrom:
      type: string
      description: |-
        Which θs BESD's recommendation is chosen among: anywhere in Θ (the paper's argmax of the
        posterior mean at τ_max), or the θs run to at least half of τ_max, a new checkpointed
        study's default (docs/acquisition.md says why).
      enum:
      - space
      - long_runs
    RecommendationRule:
      type: string
      description: Which rule chose θ* (the study's strategy and `recommend_from` decide it).
      enum:
      - posterior_mean_argmax
      - best_observed_on_model
      - best_observed_mean
      - posterior_mean_argmax_long_runs
    RecommendationView:
      allOf:
      - $ref: '#/components/schemas/ThetaView'
        description: |-
          θ* = argmax (argmin when minimising) of the posterior mean at τ_max, always a valid
          value of every parameter.
      - type: object
        required:
        - rule
        - mean
        - tau
        - n
        - cumulative_cost
        properties:
          best_gain_per_cost:
            type:
            - number
            - 'null'
            format: double
            description: |-
              The largest gain in score per unit cost one more experiment can bring (besd): a
              stopping signal. Null for the other strategies.
          best_observed:
            oneOf:
            - type: 'null'
            - $ref: '#/components/schemas/BestObservedView'
          cumulative_cost:
            type: number
            format: double
            description: Total cost spent so far.
          mean:
            type: number
            format: double
            description: Posterior mean of f(θ*, τ_max) (the observed mean for hyperband and random).
          n:
            type: integer
            description: Observations in the model.
            minimum: 0
          rule:
            $ref: '#/components/schemas/RecommendationRule'
            description: The rule that chose θ*.
          std:
            type:
            - number
            - 'null'
            format: double
            description: Posterior standard deviation there; null for hyperband and random.
          tau:
            type: integer
            format: int64
            description: τ_max.
            minimum: 0
    ResultItem:
      type: object
      description: The score reached at one budget.
      required:
      - tau
      - y
      properties:
        tau:
          type: integer
          format: int64
          minimum: 1
        y:
          type: number
          format: double
          maximum: 1000000000000
          minimum: -1000000000000
        y_var:
          type:
          - number
          - 'null'
          format: double
          minimum: 0
      additionalProperties: false
    Scale:
      type: string
      description: |-
        How a numeric parameter is spread: `log` means the model and the space-filling designs work
        in ln θ (for values spanning decades); it needs low > 0.
      enum:
      - linear
      - log
    SignIn:
      type: object
      required:
      - token
      properties:
        next:
          type:
          - string
          - 'null'
        token:
          type: string
      additionalProperties: false
    StateName:
      type: string
      description: A trial's state as the outside sees it; `expired` is a pending trial past its lease.
      enum:
      - queued
      - pending
      - complete
      - abandoned
      - failed
      - expired
    Strategy:
      type: string
      description: |-
        How a study chooses its trials: BESD (the paper's method, gain per cost over every budget)
        or one of the baselines it is compared with (EI and LCB at τ_max, Hyperband, random search).
      enum:
      - besd
      - ei
      - lcb
      - hyperband
      - random
    StudyConfig:
      type: object
      description: A study's specification with every default filled in (what identical creates compare).
      required:
      - name
      - space
      - budgets
      - costs
      - goal
      - strategy
      - initial_design
      - seed
      - lease_seconds
      - checkpoints
      properties:
        budgets:
          type: array
          items:
            type: integer
            format: int64
            minimum: 0
        checkpoints:
          type: boolean
        costs:
          type: array
          items:
            type: number
            format: double
        fidelity_kernel:
          $ref: '#/components/schemas/FidelityKernel'
          description: The model's budget feature; absent means `linear` (studies stored before the field).
        goal:
          $ref: '#/components/schemas/Goal'
        initial_design:
          $ref: '#/components/schemas/InitialDesign'
        lease_seconds:
          type: integer
          format: int64
          minimum: 0
        name:
          type: string
        recommend_from:
          $ref: '#/components/schemas/RecommendFrom'
          description: |-
            Where besd's θ* comes from; absent means `space` (studies stored before the field),
            and not written then, for the same reason.
        seed:
          type: integer
          format: int64
          minimum: 0
        space:
          type: array
          items:
            $ref: '#/components/schemas/Param'
        strategy:
          $ref: '#/components/schemas/Strategy'
        task:
          oneOf:
          - type: 'null'
          - $ref: '#/components/schemas/Task'
    StudyList:
      type: object
      required:
      - studies
      properties:
        studies:
          type: array
          items:
            $ref: '#/components/schemas/StudyView'
    StudyView:
      allOf:
      - $ref: '#/components/schemas/StudyConfig'
      - type: object
        required:
        - created_at
        - n_observations
        - trials
        - cumulative_cost
        - cost_by_budget
        properties:
          cost_by_budget:
            type: array
            items:
              $ref: '#/components/schemas/BudgetCost'
          created_at:
            type: string
            description: RFC 3339.
          cumulative_cost:
            type: number
            format: double
            description: Total cost over every budget.
          n_observations:
            type: integer
            format: int64
          trials:
            $ref: '#/components/schemas/TrialCounts'
      description: 'A study: its specification, its trials by state and what it has cost.'
    SuggestRequest:
      type: object
      description: POST /suggest.
      required:
      - study
      properties:
        count:
          type:
          - integer
          - 'null'
          format: int64
          description: How many trials (1–100, default 1).
          maximum: 100
          minimum: 1
        lease_seconds:
          type:
          - integer
          - 'null'
          format: int64
          description: This call's lease instead of the study's (1 s to a year).
          maximum: 31536000
          minimum: 1
        study:
          type: string
          pattern: ^[A-Za-z0-9._-]{1,64}$
        worker:
          type:
          - string
          - 'null'
          description: 'Who runs the trials: a worker that holds live trials gets those back first.'
          maxLength: 200
          minLength: 1
      additionalProperties: false
    SuggestResponse:
      type: object
      required:
      - trials
      properties:
        trials:
          type: array
          items:
            $ref: '#/components/schemas/SuggestedTrial'
    SuggestedTrial:
      allOf:
      - $ref: '#/components/schemas/ThetaView'
      - type: object
        required:
        - trial
        - tau
        - lease_expires_at
        - phase
        properties:
          acquisition:
            type:
            - number
            - 'null'
            format: double
            description: The acquisition value of the trial (gain per cost for besd); absent when none.
          lease_expires_at:
            type: string
            description: RFC 3339.
          phase:
            $ref: '#/components/schemas/TrialPhase'
          tau:
            type: integer
            format: int64
            minimum: 0
          trial:
            type: integer
            format: int64
      description: 'A trial to run: θ for budget τ, until the lease expires (heartbeat to extend it).'
    Task:
      type: string
      description: |-
        A task family: everything fixed about it (the table in docs/tasks.md). A study names one for
        `besd worker` and the pictures.
      enum:
      - gw10
      - gw20
      - key
      - mc
    ThetaIn:
      oneOf:
      - type: array
        items:
          $ref: '#/components/schemas/ParamValue'
      - type: object
        additionalProperties:
          $ref: '#/components/schemas/ParamValue'
        propertyNames:
          type: string
      description: 'One θ of a list (a discretization): the array in space order or the object by name.'
    ThetaView:
      type: object
      description: θ as an answer gives it.
      required:
      - theta
      - params
      properties:
        params:
          type: object
          description: The same values keyed by parameter name.
          additionalProperties:
            $ref: '#/components/schemas/ParamValue'
          propertyNames:
            type: string
        theta:
          type: array
          items:
            $ref: '#/components/schemas/ParamValue'
          description: 'In space order: a number for a float, an integer for an int, a string for a category.'
    TrialCounts:
      type: object
      description: Trials by state.
      required:
      - queued
      - pending
      - complete
      - abandoned
      - failed
      - expired
      properties:
        abandoned:
          type: integer
          format: int64
        complete:
          type: integer
          format: int64
        expired:
          type: integer
          format: int64
        failed:
          type: integer
          format: int64
        pending:
          type: integer
          format: int64
        queued:
          type: integer
          format: int64
    TrialList:
      type: object
      required:
      - trials
      properties:
        trials:
          type: array
          items:
            $ref: '#/components/schemas/TrialView'
    TrialPhase:
      type: string
      description: |-
        `initial`: the space-filling start; `model`: chosen by the strategy; `user`: enqueued
        with POST /trials.
      enum:
      - initial
      - model
      - user
    TrialResult:
      type: object
      description: One result a trial reported.
      required:
      - observation
      - tau
      - y
      properties:
        observation:
          type: integer
          format: int64
        tau:
          type: integer
          format: int64
          minimum: 0
        y:
          type: number
          format: double
        y_var:
          type:
          - number
          - 'null'
          format: double
    TrialView:
      allOf:
      - $ref: '#/components/schemas/ThetaView'
      - type: object
        required:
        - trial
        - study
        - tau
        - state
        - phase
        - created_at
        - updated_at
        - results
        properties:
          acquisition:
            type:
            - number
            - 'null'
            format: double
          created_at:
            type: string
          lease_expires_at:
            type:
            - string
            - 'null'
            description: RFC 3339; null unless handed out and not finished.
          phase:
            $ref: '#/components/schemas/TrialPhase'
          reason:
            type:
            - string
            - 'null'
          results:
            type: array
            items:
              $ref: '#/components/schemas/TrialResult'
          state:
            $ref: '#/components/schemas/StateName'
          study:
            type: string
          tau:
            type: integer
            format: int64
            minimum: 0
          trial:
            type: integer
            format: int64
          updated_at:
            type: string
          worker:
            type:
            - string
            - 'null'
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
      description: 'A token from --token is admin. Tokens from --tokens each have a role: `read` (GET routes, the dashboard, predict and acquisition), `write` (also suggest, observe, trial operations, creating studies) or `admin` (also deleting studies, backups, imports), and may be limited to studies whose name starts with a prefix. Each operation''s bearer requirement names the role it needs. A missing or unknown token is 401 `unauthorized`, a token without the role or the prefix 403 `forbidden`. The dashboard''s session cookie, from signing in with any token, only reads.'
tags:
- name: studies
  description: create, inspect and delete studies
- name: trials
  description: suggestions, leases and user-chosen trials
- name: observations
  description: results and the history
- name: model
  description: what the model believes
- name: service
  description: health, metrics, this document
- name: dashboard
  description: web pages and pictures for people
