classdef SimulationLogger < handle
% Stand-in for the course's logger (same calls from main.m): records, every tick, what
% the golden trajectory needs from main's workspace, and writes it out at the end
% instead of plotting. Both loggers share one record; the left one's dual-arm call
% (the last logging call of a tick) takes it.
  methods
    function obj = SimulationLogger(maxLoops, robot)
      global GOLDEN
      GOLDEN = nan(maxLoops, numel(golden_columns()));
    end
    function update(obj, t, loop, xdot_ref, xdot_nc_val)
    end
    function updateDualArm(obj, t, loop, left_arm, right_arm, xdot_ref, xdot_nc_val)
      global GOLDEN
      phase = evalin('caller', 'missionManager.missionPhase');
      qdl_nc = evalin('caller', 'ql_dot_nc');
      qdr_nc = evalin('caller', 'qr_dot_nc');
      if phase == 2
        mu = [evalin('caller', 'mu_a'), evalin('caller', 'mu_b')];
      else
        mu = [nan nan];
      end
      % `loop` was incremented by the integration: row k holds tick k - 2's
      % controls and the joints they produced; tick k - 2 ran at t = (k - 2) dt.
      tick = loop - 2;
      GOLDEN(tick + 1, :) = [tick, phase, ...
        left_arm.q', right_arm.q', left_arm.qdot', right_arm.qdot', ...
        qdl_nc', qdr_nc', ...
        left_arm.xdot_des', right_arm.xdot_des', ...
        left_arm.xdot_coop', right_arm.xdot_coop', mu, ...
        left_arm.wTo(1:3, 4)', right_arm.wTo(1:3, 4)', ...
        left_arm.wTt(1:3, 4)', right_arm.wTt(1:3, 4)'];
    end
    function plotAll(obj)
    end
    function plotVelocityComparison(obj, name)
    end
    function plotToolDistance(obj)
      global GOLDEN
      out = getenv('GOLDEN_OUT');
      f = fopen(out, 'w');
      fprintf(f, '%s\n', strjoin(golden_columns(), ','));
      rows = GOLDEN(~isnan(GOLDEN(:, 1)), :);
      fmt = [strjoin(repmat({'%.17g'}, 1, columns(rows)), ','), '\n'];
      fprintf(f, fmt, rows');
      fclose(f);
    end
  end
end
