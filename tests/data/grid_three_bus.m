function mpc = grid_three_bus
%GRID_THREE_BUS  A 3-bus test case written for sccopt's tests (MATPOWER format).
%   Slack at bus 10, a generator at bus 20, a 150 MW load at bus 30.

mpc.version = '2';   % a string with a % inside: '50%'

%% system MVA base
mpc.baseMVA = 100;

%% bus data
%	bus_i	type	Pd	Qd	Gs	Bs	area	Vm	Va	baseKV	zone	Vmax	Vmin
mpc.bus = [
	10	3	0	0	0	0	1	1	0	230	1	1.1	0.9;
	20	2	0	0	0	0	1	1	0	230	1	1.1	0.9;
	30	1	150	50	0	0	1	1	0	230	1	1.1	0.9;   % the load
];

%% generator data
%	bus	Pg	Qg	Qmax	Qmin	Vg	mBase	status	Pmax	Pmin
mpc.gen = [
	10, 0, 0, 100, -100, 1, 200, 1, 200, 0;
	20, 100, 0, 100, -100, 1, 100, 1, 150, 0;
	30, 0, 0, 0, 0, 1, 100, 0, 0, 0;
];

%% branch data (the second row is continued over two lines)
%	fbus	tbus	r	x	b	rateA	rateB	rateC	ratio	angle	status
mpc.branch = [
	10	20	0	0.1	0	100	100	100	0	0	1;
	20	30	0	0.2	0 ...
		100	100	100	0	0	1;
	10	30	0	0.25	0	100	100	100	0	0	1
	10	30	0	0.25	0	100	100	100	0	0	0
];

%% generator cost data
mpc.gencost = [
	2	0	0	3	0.01	10	100	0;
	2	0	0	2	20	0	0	0;
	1	0	0	2	0	0	100	1000;
];
