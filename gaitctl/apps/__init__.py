"""Layer 6, the applications: the command line, campaigns, sessions, the live view and the CSV
importer. They may use every layer below."""
