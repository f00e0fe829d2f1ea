from eval.benchmark.cli import main

main()
