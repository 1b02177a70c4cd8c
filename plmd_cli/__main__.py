from plmd_cli.cli.app import main

main()
