"""drivers — GRBL over serial: connections, the streamer, a simulated controller, the job queue."""
