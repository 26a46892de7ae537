# Router, world, coordinator and three agents, each on its own emulated host (network
# namespace) behind one switch; agent 1's link is cut for 2 s mid-run.
name: six_hosts
subnet: 10.77.0.0/24
port: 7447
hosts:
  - {name: h-router, address: 10.77.0.1, roles: [router]}
  - {name: h-world, address: 10.77.0.2, roles: [world]}
  - {name: h-coord, address: 10.77.0.3, roles: [coordinator]}
  - {name: h-agent0, address: 10.77.0.10, roles: [agent0]}
  - {name: h-agent1, address: 10.77.0.11, roles: [agent1]}
  - {name: h-agent2, address: 10.77.0.12, roles: [agent2]}
run: {scenario: hil_static_obstruction, policy: rule, max_steps: 450, episodes: 1, mode: lockstep}
partitions:
  - {host: h-agent1, at_s: 2.0, duration_s: 2.0}
