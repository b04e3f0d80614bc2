from helitwin.cli import main

raise SystemExit(main())
