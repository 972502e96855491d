# 4 drones, as printed by `SWARM_REPORTS=./out/reports docker/compose.sh 4` (docker/run.sh N generates
# docker/compose.generated.yaml for any N). Private network, multicast scouting off in every drone, the bridge
# does not masquerade (no drone traffic can leave the machine). Needs the image (docker/build-image.sh) and
# docker/out/reports writable by uid 10001; docker/run.sh does both.
services:
  drone0:
    image: swarm-node:local
    container_name: swarm-drone0
    read_only: true
    cap_drop: [ALL]
    security_opt: ["no-new-privileges:true"]
    environment:
      SWARM_ID: "0"
      SWARM_LISTEN: tcp/172.30.7.10:7447
      SWARM_INSECURE: "true"
      SWARM_CONNECT: tcp/172.30.7.11:7447
      SWARM_AGENTS_EXPECTED: "4"
      SWARM_MISSION: "default"
      SWARM_TICK_MS: "100"
      SWARM_TARGET: "0.8"
      SWARM_MAX_SECONDS: "120"
      SWARM_REPORT: /reports/drone-0.json
    volumes:
      - ./out/reports:/reports
    networks:
      swarm:
        ipv4_address: 172.30.7.10
    ports:
      # The one published port, on the host's loopback only: an observer connects here.
      - "127.0.0.1:7447:7447"
  drone1:
    image: swarm-node:local
    container_name: swarm-drone1
    read_only: true
    cap_drop: [ALL]
    security_opt: ["no-new-privileges:true"]
    environment:
      SWARM_ID: "1"
      SWARM_LISTEN: tcp/172.30.7.11:7447
      SWARM_INSECURE: "true"
      SWARM_CONNECT: tcp/172.30.7.10:7447
      SWARM_AGENTS_EXPECTED: "4"
      SWARM_MISSION: "default"
      SWARM_TICK_MS: "100"
      SWARM_TARGET: "0.8"
      SWARM_MAX_SECONDS: "120"
      SWARM_REPORT: /reports/drone-1.json
    volumes:
      - ./out/reports:/reports
    networks:
      swarm:
        ipv4_address: 172.30.7.11
  drone2:
    image: swarm-node:local
    container_name: swarm-drone2
    read_only: true
    cap_drop: [ALL]
    security_opt: ["no-new-privileges:true"]
    environment:
      SWARM_ID: "2"
      SWARM_LISTEN: tcp/172.30.7.12:7447
      SWARM_INSECURE: "true"
      SWARM_CONNECT: tcp/172.30.7.10:7447,tcp/172.30.7.11:7447
      SWARM_AGENTS_EXPECTED: "4"
      SWARM_MISSION: "default"
      SWARM_TICK_MS: "100"
      SWARM_TARGET: "0.8"
      SWARM_MAX_SECONDS: "120"
      SWARM_REPORT: /reports/drone-2.json
    volumes:
      - ./out/reports:/reports
    networks:
      swarm:
        ipv4_address: 172.30.7.12
  drone3:
    image: swarm-node:local
    container_name: swarm-drone3
    read_only: true
    cap_drop: [ALL]
    security_opt: ["no-new-privileges:true"]
    environment:
      SWARM_ID: "3"
      SWARM_LISTEN: tcp/172.30.7.13:7447
      SWARM_INSECURE: "true"
      SWARM_CONNECT: tcp/172.30.7.10:7447,tcp/172.30.7.11:7447
      SWARM_AGENTS_EXPECTED: "4"
      SWARM_MISSION: "default"
      SWARM_TICK_MS: "100"
      SWARM_TARGET: "0.8"
      SWARM_MAX_SECONDS: "120"
      SWARM_REPORT: /reports/drone-3.json
    volumes:
      - ./out/reports:/reports
    networks:
      swarm:
        ipv4_address: 172.30.7.13
networks:
  swarm:
    name: swarm-net
    driver: bridge
    driver_opts:
      com.docker.network.bridge.enable_ip_masquerade: "false"
    ipam:
      config:
        - subnet: 172.30.7.0/24
