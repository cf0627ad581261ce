from gaitctl.apps.cli import main

main()
