from eval.oracle.cli import main

main()
