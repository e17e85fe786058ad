// A small evaluator of LDPK's own lens distortion plugin classes, for the tests (tests/ldpk.py).
//
// Usage: ldpk_eval "<3DE model name>" undistort|distort
// Standard input: lines "<parameter name>\t<value>" (LDPK's built-in tde4_* parameters and the model's
// own), then a line "points <N>", then N (x, y) pairs of 3DE unit coordinates as little-endian doubles.
// Standard output: the N mapped (x, y) pairs as doubles, then N bytes, 1 where the plugin returned true.
// Exit 2 with a message on stderr for an unknown model or parameter.
#include <ldpk/tde4_ld_all_builtins.h>

#include <cstdio>
#include <cstring>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

static tde4_ld_plugin* make(const std::string& name)
	{
	std::vector<tde4_ld_plugin*> all = {
		new tde4_ldp_classic_3de_mixed_builtin, new tde4_ldp_anamorphic_deg_6_builtin,
		new tde4_ldp_radial_deg_8_builtin, new tde4_ldp_radial_decentered_deg_4_cylindric_builtin,
		new tde4_ldp_anamorphic_deg_4_rotate_squeeze_xy_builtin};
	tde4_ld_plugin* found = nullptr;
	for(tde4_ld_plugin* p : all)
		{
		char model[256];
		p->getModelName(model);
		if(!found && name == model) found = p;
		else delete p;
		}
	return found;
	}

int main(int argc, char** argv)
	{
	if(argc != 3) { std::cerr << "usage: ldpk_eval MODEL undistort|distort\n"; return 2; }
	std::unique_ptr<tde4_ld_plugin> plugin(make(argv[1]));
	if(!plugin) { std::cerr << "LDPK has no model named '" << argv[1] << "'\n"; return 2; }
	bool undistort = std::strcmp(argv[2], "undistort") == 0;
	std::string line;
	long n = -1;
	while(std::getline(std::cin, line))
		{
		if(line.rfind("points ", 0) == 0) { n = std::stol(line.substr(7)); break; }
		size_t tab = line.find('\t');
		if(tab == std::string::npos) { std::cerr << "bad parameter line: " << line << "\n"; return 2; }
		std::string name = line.substr(0, tab);
		double value = std::stod(line.substr(tab + 1));
		if(!plugin->setParameterValue(name.c_str(), value))
			{ std::cerr << "the model has no parameter '" << name << "'\n"; return 2; }
		}
	if(n < 0) { std::cerr << "no 'points N' line\n"; return 2; }
	plugin->initializeParameters();
	std::vector<double> in(2 * n), out(2 * n);
	std::vector<unsigned char> ok(n);
	if(n > 0 && std::fread(in.data(), sizeof(double), 2 * n, stdin) != size_t(2 * n))
		{ std::cerr << "expected " << n << " points\n"; return 2; }
	for(long i = 0; i < n; ++i)
		{
		double x = in[2 * i], y = in[2 * i + 1];
		ok[i] = undistort ? plugin->undistort(x, y, out[2 * i], out[2 * i + 1])
		                  : plugin->distort(x, y, out[2 * i], out[2 * i + 1]);
		}
	std::fwrite(out.data(), sizeof(double), 2 * n, stdout);
	std::fwrite(ok.data(), 1, n, stdout);
	return 0;
	}
