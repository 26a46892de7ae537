"""The runtime: wire messages, the Zenoh bus, fault injection, the router and the three node kinds (world, agent, coordinator), the decision pipeline."""
