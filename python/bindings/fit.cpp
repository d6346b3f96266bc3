// The Python module's parameters, sensitivities and fits (gameplan.Scenario.with_parameters,
// Result.jacobian / vjp, gameplan.torch).
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "gameplan/fit/scenario_fit.hpp"
#include "gameplan/fit/sensitivity.hpp"
#include "gameplan/io/observations.hpp"
#include "gameplan/io/parameters.hpp"

namespace py = pybind11;
using namespace gameplan;

void bind_fit(py::module_& m) {
  m.def("parameter_values",
        [](const std::string& text, const std::string& source, const std::vector<std::string>& paths) {
          const ScenarioDocument doc(text, source);
          std::vector<double> out;
          for (const auto& p : paths) out.push_back(doc.get(p));
          return out;
        },
        py::arg("text"), py::arg("source"), py::arg("paths"));
  m.def("with_parameters",
        [](const std::string& text, const std::string& source, const std::vector<std::string>& paths,
           const std::vector<double>& values) {
          if (paths.size() != values.size()) throw ScenarioError(source + ": as many values as paths are needed");
          ScenarioDocument doc(text, source);
          for (size_t p = 0; p < paths.size(); ++p) doc.set(paths[p], values[p]);
          (void)doc.scenario();  // the values must make a scenario
          return doc.text();
        },
        py::arg("text"), py::arg("source"), py::arg("paths"), py::arg("values"));
  py::class_<EquilibriumSensitivity>(m, "Sensitivity")
      .def(py::init([](const std::string& text, const std::string& source, const std::vector<std::string>& paths,
                       const Mat& X, const Mat& U) {
             const ScenarioDocument doc(text, source);
             ParameterizedGame family = parameterized_game(doc, paths);
             py::gil_scoped_release unlocked;
             return EquilibriumSensitivity(family, Trajectory{X, U});
           }),
           py::arg("text"), py::arg("source"), py::arg("paths"), py::arg("states"), py::arg("controls"))
      .def_property_readonly("names", &EquilibriumSensitivity::names)
      .def("derivative",
           [](const EquilibriumSensitivity& s, int p) {
             const TrajectoryDerivative d = s.derivative(p);
             return py::make_tuple(d.dX, d.dU);
           },
           py::arg("parameter"))
      .def("vjp", &EquilibriumSensitivity::vjp, py::arg("states"), py::arg("controls"))
      .def_property_readonly("weakly_active",
                             [](const EquilibriumSensitivity& s) {
                               py::list out;
                               for (const WeakRow& w : s.weakly_active()) {
                                 py::dict d;
                                 d["constraint"] = w.constraint;
                                 d["step"] = w.step;
                                 d["row"] = w.row;
                                 d["slack"] = w.slack;
                                 d["multiplier"] = w.multiplier;
                                 out.append(d);
                               }
                               return out;
                             })
      .def_property_readonly("stats", [](const EquilibriumSensitivity& s) {
        const SensitivityStats& st = s.stats();
        py::dict d;
        d["unknowns"] = st.unknowns;
        d["active_rows"] = st.active_rows;
        d["kkt_residual"] = st.kkt_residual;
        d["feasibility"] = st.feasibility;
        d["build_ms"] = st.build_ms;
        d["factor_ms"] = st.factor_ms;
        return d;
      });
  m.def("fit",
        [](const std::string& text, const std::string& source, const std::string& csv, const std::string& csv_source,
           const std::vector<std::string>& paths, double noise, int max_iterations) {
          const ScenarioDocument doc(text, source);
          const std::vector<Observation> obs = read_observations_csv(csv, csv_source, doc.scenario().game);
          FitOptions options;
          options.max_iterations = max_iterations;
          ScenarioFit f;
          {
            py::gil_scoped_release unlocked;
            f = fit_scenario(doc, obs, {paths, noise}, options);
          }
          py::dict out;
          py::list params;
          for (size_t p = 0; p < f.result.parameters.size(); ++p) {
            const FitParameter& fp = f.result.parameters[p];
            py::dict d;
            d["name"] = fp.name;
            d["value"] = fp.value;
            d["stderr"] = fp.standard_error;
            d["identifiable"] = fp.identifiable;
            d["at_bound"] = fp.at_bound;
            d["shared_by"] = f.groups[p];
            params.append(d);
          }
          out["parameters"] = params;
          out["status"] = to_string(f.result.status);
          out["message"] = f.result.message;
          out["warning"] = f.result.warning;
          out["residual"] = f.result.rms;
          out["initial_residual"] = f.result.initial_rms;
          out["iterations"] = f.result.iterations;
          out["solves"] = f.result.solves;
          out["time_ms"] = f.result.time_ms;
          out["fitted_text"] = f.fitted_text;
          out["observations"] = obs.size();
          return out;
        },
        py::arg("text"), py::arg("source"), py::arg("csv"), py::arg("csv_source"), py::arg("paths"), py::arg("noise"),
        py::arg("max_iterations"));
  m.def("refine",
        [](const std::string& text, const std::string& source, const Mat& X, const Mat& U, int iterations) {
          const Game g = parse_scenario(text, source).game;
          Trajectory t;
          {
            py::gil_scoped_release unlocked;
            t = refine_equilibrium(g, Trajectory{X, U}, iterations);
          }
          return py::make_tuple(t.X, t.U);
        },
        py::arg("text"), py::arg("source"), py::arg("states"), py::arg("controls"), py::arg("iterations"));
}
