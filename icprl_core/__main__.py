from icprl_core.cli import main

main()
