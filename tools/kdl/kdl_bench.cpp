// kdl_bench: what one jogging step costs with Orocos KDL, to set beside `rexy bench jog`.
//
// One step = forward kinematics (ChainFkSolverPos_recursive), the Jacobian
// (ChainJntToJacSolver) and one velocity-IK solve with null-space optimisation
// (ChainIkSolverVel_pinv_nso, library defaults eps 1e-5, maxiter 150, alpha 0.25), at joint
// positions that change every step. The robot comes from the same CSV files rexy reads
// (interface.md): base compensation, standard-DH segments, end-effector compensation.
//
// Usage: kdl_bench --dh DH.csv [--comp COMP.csv] [--limits LIMITS.csv] [--steps N]
//        kdl_bench --dh DH.csv [--comp COMP.csv] --pose Q1,Q2,...   (prints T_eb, to check)
// Prints one JSON object: {"dof", "steps", "ns_per_step", "fk_ns", "jac_ns", "nso_ns",
// "errors", "checksum"}; the last three per-part figures come from separate timing loops.

#include <kdl/chain.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainiksolvervel_pinv_nso.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <kdl/frames.hpp>
#include <kdl/jacobian.hpp>
#include <kdl/jntarray.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

using Row = std::map<std::string, std::string>;

std::string trim(const std::string& s) {
    const auto b = s.find_first_not_of(" \t\r");
    if (b == std::string::npos) return "";
    const auto e = s.find_last_not_of(" \t\r");
    return s.substr(b, e - b + 1);
}

std::vector<std::string> split(const std::string& line) {
    std::vector<std::string> cells;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) cells.push_back(trim(cell));
    return cells;
}

// Rows of a robot CSV file keyed by header name; '#' lines and blank lines skipped.
std::vector<Row> read_table(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw std::runtime_error(path + ": cannot open");
    std::vector<std::string> header;
    std::vector<Row> rows;
    std::string raw;
    int lineno = 0;
    while (std::getline(in, raw)) {
        ++lineno;
        const std::string line = trim(raw);
        if (line.empty() || line[0] == '#') continue;
        auto cells = split(line);
        if (header.empty()) {
            header = cells;
            continue;
        }
        if (cells.size() != header.size())
            throw std::runtime_error(path + ":" + std::to_string(lineno) + ": wrong cell count");
        Row row;
        for (size_t i = 0; i < cells.size(); ++i) row[header[i]] = cells[i];
        rows.push_back(row);
    }
    return rows;
}

double num(const Row& row, const std::string& key, double fallback, bool required) {
    const auto it = row.find(key);
    if (it == row.end() || it->second.empty()) {
        if (required) throw std::runtime_error("missing column " + key);
        return fallback;
    }
    return std::stod(it->second);
}

KDL::Frame comp_frame(const Row& r) {
    // R = Rz(gamma) Ry(beta) Rx(alpha); KDL's RPY(roll, pitch, yaw) = Rz(yaw) Ry(pitch) Rx(roll)
    return KDL::Frame(KDL::Rotation::RPY(num(r, "alpha", 0, true), num(r, "beta", 0, true),
                                         num(r, "gamma", 0, true)),
                      KDL::Vector(num(r, "x", 0, true), num(r, "y", 0, true),
                                  num(r, "z", 0, true)));
}

struct Args {
    std::string dh, comp, limits;
    long steps = 100000;
    std::vector<double> pose_q;  // --pose Q1,...: print T_eb at Q and exit (to check the chain)
};

Args parse_args(int argc, char** argv) {
    Args a;
    for (int i = 1; i < argc; ++i) {
        const std::string k = argv[i];
        if (i + 1 >= argc) throw std::runtime_error("missing value after " + k);
        const std::string v = argv[++i];
        if (k == "--dh") a.dh = v;
        else if (k == "--comp") a.comp = v;
        else if (k == "--limits") a.limits = v;
        else if (k == "--steps") a.steps = std::stol(v);
        else if (k == "--pose")
            for (const auto& c : split(v)) a.pose_q.push_back(std::stod(c));
        else throw std::runtime_error("unknown argument " + k);
    }
    if (a.dh.empty()) throw std::runtime_error("--dh DH.csv is required");
    if (a.steps <= 0) throw std::runtime_error("--steps must be positive");
    return a;
}

using Clock = std::chrono::steady_clock;

double ns_since(Clock::time_point t0, long steps) {
    return std::chrono::duration<double, std::nano>(Clock::now() - t0).count() /
           static_cast<double>(steps);
}

}  // namespace

int main(int argc, char** argv) try {
    const Args args = parse_args(argc, argv);

    KDL::Chain chain;
    KDL::Frame base = KDL::Frame::Identity(), end_eff = KDL::Frame::Identity();
    if (!args.comp.empty()) {
        for (const auto& r : read_table(args.comp)) {
            const auto f = r.find("frame");
            if (f == r.end()) throw std::runtime_error(args.comp + ": no frame column");
            if (f->second == "base") base = comp_frame(r);
            if (f->second == "endEff") end_eff = comp_frame(r);
        }
    }
    chain.addSegment(KDL::Segment(KDL::Joint(KDL::Joint::Fixed), base));
    for (const auto& r : read_table(args.dh)) {
        const auto t = r.find("type");
        const bool prismatic = t != r.end() && (t->second == "P" || t->second == "p");
        // Segment pose = joint.pose(q) * f_tip: Rz(q) (or Tz(q)) then the DH frame.
        chain.addSegment(KDL::Segment(
            KDL::Joint(prismatic ? KDL::Joint::TransZ : KDL::Joint::RotZ),
            KDL::Frame::DH(num(r, "a", 0, true), num(r, "alpha", 0, true), num(r, "d", 0, true),
                           num(r, "theta", 0, false))));
    }
    chain.addSegment(KDL::Segment(KDL::Joint(KDL::Joint::Fixed), end_eff));
    const unsigned n = chain.getNrOfJoints();

    // Joint motion: a sinusoid about the middle of each joint's range (+-1 rad without limits).
    std::vector<double> mid(n, 0.0), amp(n, 1.0);
    if (!args.limits.empty()) {
        const auto rows = read_table(args.limits);
        if (rows.size() != n) throw std::runtime_error(args.limits + ": row count != joints");
        for (unsigned i = 0; i < n; ++i) {
            const double lo = num(rows[i], "qmin", 0, true), hi = num(rows[i], "qmax", 0, true);
            mid[i] = 0.5 * (lo + hi);
            amp[i] = 0.3 * (hi - lo);
        }
    }

    if (!args.pose_q.empty()) {
        if (args.pose_q.size() != n) throw std::runtime_error("--pose needs one value per joint");
        KDL::JntArray qp(n);
        for (unsigned i = 0; i < n; ++i) qp(i) = args.pose_q[i];
        KDL::Frame t;
        KDL::ChainFkSolverPos_recursive(chain).JntToCart(qp, t);
        std::printf("{\"T_eb\": [");
        for (int r = 0; r < 3; ++r)
            std::printf("[%.17g, %.17g, %.17g, %.17g], ", t.M(r, 0), t.M(r, 1), t.M(r, 2), t.p(r));
        std::printf("[0, 0, 0, 1]]}\n");
        return 0;
    }

    KDL::JntArray opt_pos(n), weights(n);
    for (unsigned i = 0; i < n; ++i) {
        opt_pos(i) = mid[i];
        weights(i) = 1.0;
    }
    KDL::ChainFkSolverPos_recursive fk(chain);
    KDL::ChainJntToJacSolver jac_solver(chain);
    KDL::ChainIkSolverVel_pinv_nso ik(chain, opt_pos, weights);  // default eps, maxiter, alpha

    KDL::JntArray q(n), qdot(n);
    KDL::Frame pose;
    KDL::Jacobian jac(n);
    const KDL::Twist dx(KDL::Vector(0.05, -0.02, 0.03), KDL::Vector(0.1, 0.0, -0.05));
    // The configurations are computed before timing (no sin() in the timed loops): a table of
    // kTable joint vectors along the sinusoid, cycled through.
    constexpr long kTable = 1000;
    std::vector<KDL::JntArray> table(kTable, KDL::JntArray(n));
    for (long k = 0; k < kTable; ++k)
        for (unsigned i = 0; i < n; ++i)
            table[k](i) = mid[i] + amp[i] * std::sin(2.0 * M_PI * k / kTable * (1.0 + i % 3) + i);
    auto set_q = [&](long k) { q = table[k % kTable]; };

    long errors = 0;
    double checksum = 0.0;
    auto whole_step = [&](long k) {
        set_q(k);
        if (fk.JntToCart(q, pose) < 0) ++errors;
        if (jac_solver.JntToJac(q, jac) < 0) ++errors;
        if (ik.CartToJnt(q, dx, qdot) < 0) ++errors;
        checksum += pose.p.x() + jac(0, 0) + qdot(0);
    };

    for (long k = 0; k < args.steps / 10 + 1; ++k) whole_step(k);  // warm-up
    errors = 0;
    auto t0 = Clock::now();
    for (long k = 0; k < args.steps; ++k) whole_step(k);
    const double ns_step = ns_since(t0, args.steps);

    t0 = Clock::now();
    for (long k = 0; k < args.steps; ++k) {
        set_q(k);
        fk.JntToCart(q, pose);
        checksum += pose.p.x();
    }
    const double ns_fk = ns_since(t0, args.steps);
    t0 = Clock::now();
    for (long k = 0; k < args.steps; ++k) {
        set_q(k);
        jac_solver.JntToJac(q, jac);
        checksum += jac(0, 0);
    }
    const double ns_jac = ns_since(t0, args.steps);
    t0 = Clock::now();
    for (long k = 0; k < args.steps; ++k) {
        set_q(k);
        ik.CartToJnt(q, dx, qdot);
        checksum += qdot(0);
    }
    const double ns_nso = ns_since(t0, args.steps);

    std::printf("{\"dof\": %u, \"steps\": %ld, \"ns_per_step\": %.1f, \"fk_ns\": %.1f, "
                "\"jac_ns\": %.1f, \"nso_ns\": %.1f, \"errors\": %ld, \"checksum\": %.6g}\n",
                n, args.steps, ns_step, ns_fk, ns_jac, ns_nso, errors, checksum);
    return errors == 0 ? 0 : 1;
} catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
}
