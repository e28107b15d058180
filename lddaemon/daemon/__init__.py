"""The daemon process shell: loop pacing, systemd integration, real-time setup, logging, ctl."""
