from opnav.cli import main

main()
