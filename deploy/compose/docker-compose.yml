# besd and a pool of exec workers on one machine:
#
#   export BESD_TOKEN=$(openssl rand -hex 16)
#   docker compose -f deploy/compose/docker-compose.yml up --build
#
# The server keeps its history in the besd-data volume. Each worker runs deploy/example's
# objective for every trial it is given; put your own command (and an image that has what it
# needs) in its place. More workers: --scale worker=N, or change deploy.replicas.
services:
  server:
    build: ../..
    image: besd:latest
    command: ["besd", "serve", "--addr", "0.0.0.0:8080", "--db", "/data/besd.db"]
    environment:
      BESD_TOKEN: ${BESD_TOKEN:?set BESD_TOKEN}
    volumes:
      - besd-data:/data
    ports:
      - "127.0.0.1:8080:8080"
    healthcheck:
      test: ["CMD", "besd", "healthcheck", "--addr", "127.0.0.1:8080"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 10s
    # SIGTERM: running requests finish and queued writes commit.
    stop_grace_period: 30s

  worker:
    image: besd:latest
    command:
      ["besd", "run", "--server", "http://server:8080", "--study", "demo",
       "--spec", "/example/study.json", "--max-trials", "20", "--timeout", "600",
       "--", "sh", "/example/objective.sh"]
    environment:
      BESD_TOKEN: ${BESD_TOKEN:?set BESD_TOKEN}
    volumes:
      - ../example:/example:ro
    depends_on:
      server:
        condition: service_healthy
    deploy:
      replicas: 4
    # SIGTERM: the worker gives its trial back and kills the command.
    stop_grace_period: 30s

volumes:
  besd-data:
