"""Starting runs: the launcher (bench run), multi-host deployment (bench deploy), compose files, process plans, run summaries, task executors, config validation."""
