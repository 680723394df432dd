from stewart.cli import main

raise SystemExit(main())
