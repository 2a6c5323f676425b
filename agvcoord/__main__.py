from agvcoord.cli import main

main()
